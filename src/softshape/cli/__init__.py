"""softshape.cli"""
