# One image for every production process of docker-compose.yml: migrate, api, worker, beat.
# Configuration comes only from the environment (DATABASE_URL, BROKER_URL, SECRET_KEY, ...);
# nothing is written to a shared disk: the database holds all state and all files.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLCONFIGDIR=/tmp/matplotlib

WORKDIR /srv/drivebench

# Dependencies first, so that a code change does not reinstall them.
COPY pyproject.toml README.md ./
RUN mkdir -p app worker && touch app/__init__.py worker/__init__.py \
    && pip install . \
    && pip uninstall -y drivebench

# The whole checkout (minus .dockerignore): app/, worker/, migrations/, templates/, static/, ...
COPY . .
# Editable install: the migrations and templates are read from this checkout.
RUN pip install --no-deps -e . \
    && useradd --system --uid 10001 --home-dir /srv/drivebench drivebench

USER drivebench
EXPOSE 8000
CMD ["drivebench", "api", "--host", "0.0.0.0", "--port", "8000"]
