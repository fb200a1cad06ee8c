"""The pages: dashboard, upload form, session and trial pages, served from Django templates."""
