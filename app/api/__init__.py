"""The HTTP shell: FastAPI routes, one module per resource, over the store and the measurement core."""
