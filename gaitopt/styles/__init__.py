"""Styles: how a gait looks, named.

:mod:`gaitopt.styles.catalogue` holds the study's six walking verbs (drag, lope, saunter, shuffle,
skim, stagger) with the meanings and training sentences its viewers were shown; the rest of this
package measures gaits against them.
"""

from gaitopt.styles.catalogue import CATALOGUE, Label, label

__all__ = ["CATALOGUE", "Label", "label"]
