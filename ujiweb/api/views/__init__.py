"""The REST API's views, one module per resource. Each view parses the request, finds its
objects through the selectors (the access policy), calls one service and serializes."""
