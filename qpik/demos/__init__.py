"""Application code on top of the library: the scenes ``qpik demo`` runs (:mod:`.circle`,
:mod:`.obstacle`, :mod:`.mpc`), their figures (:mod:`.plotting`) and what the example
scripts of the notes' gallery share (:mod:`.gallery`). Nothing in the library imports
from here."""
