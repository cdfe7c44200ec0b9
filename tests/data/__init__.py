"""Reference arrays of the tests (``*.npz``) and the script that makes them."""
