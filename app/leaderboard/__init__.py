"""Leaderboards: ranking queries (DESIGN §5) and their JSON API."""
