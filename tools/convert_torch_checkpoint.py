#!/usr/bin/python3
"""Converts a PyTorch checkpoint (.pth / .tar: a state_dict, or a dict holding one under 'state_dict',
'model' or 'net') into safetensors that `lac_gwcnet(weights=...)` / `--weights` load.

  /usr/bin/python3 tools/convert_torch_checkpoint.py checkpoint.tar -o lac.safetensors [--strip-prefix module.]

Keys keep their names (the toolkit also accepts DataParallel's "module." prefix); float tensors are
written as F32 (or F64 with --keep-f64), integer buffers (num_batches_tracked) as I64. Needs Debian's
python3-torch; writes the file atomically (temporary file + rename).
"""
import argparse
import json
import os
import struct
import sys
import tempfile


def write_safetensors(path, tensors):
    """Writes {name: float32 / float64 / int64 torch tensor} atomically; returns the data size."""
    import torch
    header, blobs, offset = {}, [], 0
    for name in sorted(tensors):
        t = tensors[name].detach().cpu().contiguous()
        dtype = {torch.float32: "F32", torch.float64: "F64", torch.int64: "I64"}[t.dtype]
        data = t.numpy().tobytes()
        header[name] = {"dtype": dtype, "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".safetensors_")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(struct.pack("<Q", len(text)) + text)
            for b in blobs:
                f.write(b)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return offset


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint")
    p.add_argument("-o", "--output", required=True)
    p.add_argument("--strip-prefix", default="", help="remove this prefix from every key that has it")
    p.add_argument("--keep-f64", action="store_true", help="keep float64 tensors as F64")
    args = p.parse_args()
    import torch
    try:
        obj = torch.load(args.checkpoint, map_location="cpu")
    except Exception as e:  # noqa: BLE001 - any unreadable file is the user's error here
        sys.exit("error: cannot read checkpoint '%s': %s" % (args.checkpoint, e))
    if isinstance(obj, dict):
        for key in ("state_dict", "model", "net"):
            if key in obj and isinstance(obj[key], dict):
                obj = obj[key]
                break
    if not isinstance(obj, dict) or not obj or not all(torch.is_tensor(v) for v in obj.values()):
        sys.exit("error: '%s' holds no state_dict (a dict of tensors)" % args.checkpoint)
    tensors = {}
    for name, t in obj.items():
        key = name[len(args.strip_prefix):] if args.strip_prefix and name.startswith(args.strip_prefix) else name
        t = t.detach().cpu()
        if t.is_floating_point():
            t = t.double() if (args.keep_f64 and t.dtype == torch.float64) else t.float()
        else:
            t = t.long()
        tensors[key] = t
    offset = write_safetensors(args.output, tensors)
    print("wrote %s: %d tensors, %d bytes of data" % (args.output, len(tensors), offset))


if __name__ == "__main__":
    main()
