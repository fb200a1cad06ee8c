"""Who may do what: the access policy (:mod:`ujiweb.access.policy`).

It sits above the models it reads (labs and memberships, sessions and their sharing) and
below every selector and service, which scope their querysets through it.
"""
