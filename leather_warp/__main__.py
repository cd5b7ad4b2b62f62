"""``python -m leather_warp …`` runs the command line, as ``leather-warp …`` does."""

from .cli import main_entry

if __name__ == "__main__":
    main_entry()
