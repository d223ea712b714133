"""insactor.hal"""
