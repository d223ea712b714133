"""Skill-controller training (torch; an optional extra, never imported at run time)."""
