//! Image output: multichannel OpenEXR, PNG previews, and image comparison. Stub.
