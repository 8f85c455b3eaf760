"""Test support for users' tests and ours: the launch-free harness (:mod:`.harness`)."""
