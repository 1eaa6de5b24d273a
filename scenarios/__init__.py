"""The scenarios the paper package ships (package data of quadform_blocks; see quadform.shipped)."""
