"""SureGrip Lab: the test-bench harness for climbing-robot spine grippers."""

__version__ = "0.1.0"
