"""insactor.controller"""
