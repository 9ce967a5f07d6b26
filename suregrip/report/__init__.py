"""Presentation: console tables now; figures, HTML, PDF and LaTeX reports later."""
