"""``configs/orient_many.py`` with nothing held out: the shipped ensemble's second classifier
fine-tuned on every collection this project has (issue 31), for shipping once ``orient_many``
has shown, on the collections it never saw, that the added collections help."""

from orient_many import many_collections


def get_config():
    return many_collections("orient_all", holdout=())
