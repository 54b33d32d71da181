"""What the tests import: fakes, helpers, harnesses, the test FMUs and test data (no tests)."""
