#!/usr/bin/env python3
"""Lists the functions of object files whose code an AVX2-only CPU (AMD Zen 1) cannot run.

usage: non_avx2_code.py [--objdump PATH] [--allow REGEX] [--only NAME,...] OBJECT...
Disassembles each object (objdump -d -C; an argument may hold several, ';'-separated, as CMake's
$<TARGET_OBJECTS> gives them) and reports every function holding an instruction with an EVEX
encoding (zmm, xmm16-31 / ymm16-31, mask registers k0-k7, {...} decorations, EVEX-only mnemonics
such as VPTERNLOG or VMOVDQU8) or from GFNI, VAES, VPCLMULQDQ or AVX-VNNI, unless its demangled
name matches --allow (the AVX-512 kernels, which run only when ActiveSimd() is avx512). --only
keeps the objects of the named sources (hamming.cc: hamming.cc.o). Exit status: 0 when none, 1
when some (each listed with one such instruction), 2 when --only names a source with no object.
"""
import argparse
import os
import re
import subprocess
import sys

EVEX_REGISTER = re.compile(r"%(zmm\d+|[xy]mm(1[6-9]|2\d|3[01])|k[0-7])\b")
EVEX_ONLY = re.compile(
    r"^(vpternlog|vmovdqu(8|16|32|64)|vmovdqa(32|64)|vperm[it]2|vpermb|vpermw|vpcompress|vpexpand|"
    r"vpopcnt|vpmov((s|us)?(wb|db|qb|dw|qw|qd)\b|m2|[bwdq]2m)|vprol|vpror|vextract[if](32|64)x|"
    r"vinsert[if](32|64)x|vshuf[if](32|64)x|vbroadcast[if](32|64)x|vp(min|max)[su]q|vpabsq|vpsraq|"
    r"vps(ll|rl|ra)vw|vpmultishift|vpshl?d|vpshr?d|vdbpsadbw|vfixupimm|vrange|vreduce|vscalef|"
    r"vgetexp|vgetmant|vpconflict|vplzcnt|vrndscale|vrcp14|vrsqrt14|valign[dq]|vpcmpu?[bwdq]\b|"
    r"vpmullq|vpblendm|vblendm|vptestn?m|vcvt\w*(uqq|2qq|qq2|udq2|2udq|usi)|k[a-z]+|vp2intersect)")
NOT_ZEN1 = re.compile(r"^(\{vex\}|gf2p8|vaes|vpclmul|vpdp(bu|ws)sd)")


def scan(objdump, path, allow):
    out = subprocess.run([objdump, "-d", "-C", "--no-show-raw-insn", path], check=True,
                         capture_output=True, text=True).stdout
    function, found = None, {}
    for line in out.splitlines():
        header = re.match(r"^[0-9a-f]+ <(.*)>:$", line)
        if header:
            function = header.group(1)
            continue
        parts = line.split("\t")
        if function is None or len(parts) < 2 or not re.match(r"^\s*[0-9a-f]+:$", parts[0]):
            continue
        insn = parts[1].split("#")[0].split("<")[0].strip()  # no comments, no symbol names
        mnemonic = insn.split(" ")[0]
        bad = (EVEX_REGISTER.search(insn) or "{" in insn or EVEX_ONLY.match(mnemonic) or
               NOT_ZEN1.match(mnemonic) or NOT_ZEN1.match(insn))
        if bad and not (allow and allow.search(function)) and function not in found:
            found[function] = insn
    return found


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--objdump", default="objdump")
    parser.add_argument("--allow", default="")
    parser.add_argument("--only", default="")
    parser.add_argument("objects", nargs="+")
    args = parser.parse_args()
    allow = re.compile(args.allow) if args.allow else None
    objects = [o for arg in args.objects for o in arg.split(";") if o]
    if args.only:
        names = [n for n in args.only.split(",") if n]
        kept = [o for o in objects if os.path.basename(o).rsplit(".", 1)[0] in names]
        missing = sorted(set(names) - {os.path.basename(o).rsplit(".", 1)[0] for o in kept})
        if missing:
            print("no object for " + ", ".join(missing))
            return 2
        objects = kept
    bad = 0
    for path in objects:
        for function, insn in scan(args.objdump, path, allow).items():
            print(f"{path}: {function}: {insn}")
            bad += 1
    print(f"{len(objects)} objects, {bad} functions with code an AVX2-only CPU lacks")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
