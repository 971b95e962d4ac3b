"""``python -m bgfdi_cli`` runs the ``bgfdi`` command."""

from bgfdi_cli.cli import main

if __name__ == "__main__":
    main()
