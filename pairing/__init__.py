"""The `pairing` command line and its study configuration."""
