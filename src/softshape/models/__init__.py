"""softshape.models"""
