"""softshape.io"""
