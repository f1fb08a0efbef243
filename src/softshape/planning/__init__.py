"""softshape.planning"""
