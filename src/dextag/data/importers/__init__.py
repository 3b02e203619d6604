"""Importers: external recordings/datasets -> `dextag.data.demo.Demo`.

`wuji_glove` (JSONL/MCAP glove recordings) and `oakink2` (OakInk2 preview pickles).
"""
