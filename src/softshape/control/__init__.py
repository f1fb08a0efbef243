"""softshape.control"""
