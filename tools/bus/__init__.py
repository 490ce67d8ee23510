"""The transports a run starts: bus specifications, the python-can-remote server on 127.0.0.1, the
hub that carries several clients, and the view that counts what crosses a bus."""
