"""The views, one module per page: each parses, checks access through a selector, calls one
service or query, and renders."""
