"""C sources of the FMUs quadform builds (package data; see quadform.fmu.build)."""
