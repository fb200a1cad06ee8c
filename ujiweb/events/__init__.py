"""Named events of a trial (onset, contact, release...): capture frames the exports read
angle values at and time-normalise between."""
