"""Helpers shared by the tests (not tests themselves): imported as ``support.<module>``.

``pytest.ini`` puts ``test/`` on the path (``pythonpath``), so no test edits ``sys.path``.
"""
