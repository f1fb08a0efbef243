"""softshape.plotting"""
