"""Compressed fields with a certified added error.

``codec`` (the coded form and the reader contract), ``dct`` and ``lowrank`` (the
codecs), ``entropy`` (zstd streams), ``certify`` (the writer that measures every
sample), ``compressed`` (:class:`~rif.store.compressed.CompressedField`, relit from
its coded form) and ``file`` (the ``.rifz`` file).
"""
