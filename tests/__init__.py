"""The tests, laid out like the package: tests/<concern>/ tests hapc_drake/<concern>/."""
