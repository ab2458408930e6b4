"""Alembic's environment: migrations run on the connection service.db.migrate hands over
(the service never reads an alembic.ini)."""

from alembic import context

from service.db import METADATA

connection = context.config.attributes["connection"]
context.configure(connection=connection, target_metadata=METADATA, render_as_batch=True)
with context.begin_transaction():
    context.run_migrations()
