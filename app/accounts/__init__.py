"""Accounts: users (argon2 passwords, roles user/admin) and API tokens (shown once, hashed, expiring)."""
