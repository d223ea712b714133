"""insactor.sim"""
