"""Generated code. DO NOT EDIT: run `make derive`."""
