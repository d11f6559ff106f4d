# Cross-module and recorded-replay tests.
