"""Tools run on demand, not tests: the equivalence of two checkouts, the import
structure of a package, mutation testing, hostile and measurement harnesses."""
