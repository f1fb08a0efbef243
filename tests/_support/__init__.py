"""Test support of softshape (toy models, reference twins, recording drivers): not the product.

``tests/conftest.py`` puts ``tests/`` on ``sys.path``, so tests import ``_support.<module>``.
"""
