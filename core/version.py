"""The version of flaptui's engine, recorded in every stored result's provenance."""

__version__ = "0.1.0"
