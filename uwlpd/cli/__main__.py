"""``python -m uwlpd.cli``: the same as the ``uwlpd`` command."""

from uwlpd.cli.main import main

main()
