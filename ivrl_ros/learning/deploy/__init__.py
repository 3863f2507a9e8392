"""Deployment: the torch-free policy formats that leave the trainer.

* ``blobs``        the signed frame of weight and ONNX blobs (magic, version, sha256, HMAC)
* ``onnx_export``  an Actor's network step as an ONNX graph (console ``ivrl_export``)
* ``onnx_policy``  the ONNX Runtime agent backend (imports no torch)
"""
