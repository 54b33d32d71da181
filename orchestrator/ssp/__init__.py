"""The SSP reader: SSD/SSV parsing and validation, archives, units."""
