"""``python -m edem_validation.checks.silo``: write the silo's settled packings (about two minutes)."""

from .cases import write_packings

write_packings()
