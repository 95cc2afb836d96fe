"""Set-up of the study tests (issue #12): helpers live next to the tests (study_*.py)."""
