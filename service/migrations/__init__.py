"""Alembic migrations of the one schema (service/db.py); run by service.db.migrate."""
