"""``python -m cotsuav`` runs the command line."""

from .cli import app

app(prog_name="cotsuav")
