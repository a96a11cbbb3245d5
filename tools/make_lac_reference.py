#!/usr/bin/python3
"""Regenerates a LaC reference set like ../shared/lac_reference from a checkout of the official code.

  /usr/bin/python3 tools/make_lac_reference.py --official DIR --left L.png --right R.png --gt GT.png \
      [--crop ROW,COL,H,W] [--gt-scale 16] [--seed 1] -o ref.safetensors

--official: SpadeLiu/Lac-GwcNet (a work tree or a bare git directory, as for tools/bench_lac_torch.py).
Follows the procedure of ../shared/lac_reference/README.md: the official constructor (its own init)
under torch.manual_seed(seed); per batch-norm layer in module order gamma ~ U(0.6, 1.4), beta ~ N(0,
0.2); running statistics re-estimated by one eval-branch forward of the pair with every BN in
training mode and a cumulative average; then running_mean += N(0, 1) * 0.1 * sqrt(running_var) and
running_var *= U(0.8, 1.25) per channel. Writes the state_dict, the preprocessed inputs, the CSR /
DSR (fixed) / no-refinement outputs, the eval-forward intermediates (LSP maps, features, CSR offsets
and modulation, pred3), and one training step (the four training disparities, the loss terms and
the gradients of the README's twelve parameters). Single thread, float32, CPU.
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_lac_torch import extract_official, provide_unused_imports  # noqa: E402
from convert_torch_checkpoint import write_safetensors  # noqa: E402

GRAD_PARAMS = [
    "feature_extraction.firstconv.0.0.weight", "feature_extraction.layer2.0.conv1.0.0.weight",
    "feature_extraction.lastconv.2.weight", "feature_extraction.embedding_l2.0.0.weight", "dres0.0.0.weight",
    "dres2.conv1.0.0.weight", "dres2.conv6.0.weight", "classif3.2.weight",
    "refine_module.feature_net.Conv1.conv.0.weight", "refine_module.feature_net.Conv_1x1.weight",
    "refine_module.offset_conv.p_conv.weight", "refine_module.offset_conv.m_conv.weight"]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--official", required=True)
    p.add_argument("--left", required=True)
    p.add_argument("--right", required=True)
    p.add_argument("--gt", required=True)
    p.add_argument("--gt-scale", type=float, default=16.0, help="GT PNG value per pixel of disparity")
    p.add_argument("--crop", default="80,64,128,256", help="row,col,height,width")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("-o", "--output", required=True)
    args = p.parse_args()

    import numpy as np
    import torch
    import torch.nn as nn
    from PIL import Image
    torch.set_num_threads(1)
    torch.Tensor.cuda = lambda self, *a, **k: self
    sys.path.insert(0, extract_official(args.official))
    provide_unused_imports()
    from networks.stackhourglass import PSMNet

    r, c, h, w = (int(v) for v in args.crop.split(","))
    mean = torch.tensor([0.485, 0.456, 0.406]).view(3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(3, 1, 1)

    def load(path):
        img = np.asarray(Image.open(path).convert("RGB"))[r:r + h, c:c + w]
        t = torch.from_numpy(img.copy()).permute(2, 0, 1).float().div(255)
        return ((t - mean) / std).unsqueeze(0)

    left, right = load(args.left), load(args.right)
    gt_img = Image.open(args.gt)
    if gt_img.mode == "P":  # palette PNG (tsukuba): the disparity is the palette gray value
        gt_img = gt_img.convert("L")
    gt = torch.from_numpy(np.asarray(gt_img, dtype=np.float32)[r:r + h, c:c + w] / args.gt_scale).unsqueeze(0)

    settings = {"win_w": 3, "win_h": 3, "dilation": [1, 2, 4, 8]}
    torch.manual_seed(args.seed)
    model = PSMNet(192, 4, "separate", settings, True, "csr")
    bns = [m for m in model.modules() if isinstance(m, (nn.BatchNorm2d, nn.BatchNorm3d))]
    with torch.no_grad():
        for m in bns:
            m.weight.uniform_(0.6, 1.4)
            m.bias.normal_(0, 0.2)
        for m in bns:
            m.reset_running_stats()
            m.momentum = None
        model.eval()
        for m in bns:
            m.train()
        model(left, right, None)
        for m in bns:
            m.running_mean += torch.randn(m.num_features) * 0.1 * m.running_var.sqrt()
            m.running_var *= torch.empty(m.num_features).uniform_(0.8, 1.25)
            m.momentum = 0.1
    state = {k: v.clone() for k, v in model.state_dict().items()}
    out = dict(state)
    out["input.left"], out["input.right"], out["input.gt_disp"] = left, right, gt

    def build(refine):
        m = PSMNet(192, 4, "separate", settings, True, refine if refine != "none" else "csr")
        m.load_state_dict(state)
        if refine == "dsr":
            inner = m.refine_module

            class FixedDsr(nn.Module):
                def __init__(self, mod):
                    super().__init__()
                    self.m = mod

                def forward(self, img, disp):
                    return self.m(img, disp.squeeze(1))[0]
            m.refine = "dsr"
            m.refine_module = FixedDsr(inner)
        if refine == "none":  # the forward then returns pred3; the refine branch is skipped
            class Skip(nn.Module):
                def forward(self, img, disp):
                    return disp
            m.refine = None
            m.refine_module = Skip()
        return m.eval()

    inter = {}
    with torch.no_grad():
        csr = build("csr")
        def keep(key, pick):  # a forward hook that records and returns None (keeps the output)
            def hook(mod, inputs, output):
                inter.setdefault(key, pick(output).detach().clone())
            return hook

        def features(mod, inputs, output):  # called for the left image first, then the right
            inter.setdefault("inter.targetimg_fea" if "inter.refimg_fea" in inter else "inter.refimg_fea",
                             output.detach().clone())
        fe = csr.feature_extraction
        hooks = [fe.to_sf_l2.register_forward_hook(keep("inter.lsp_l2", lambda o: o[0])),
                 fe.to_sf_l3.register_forward_hook(keep("inter.lsp_l3", lambda o: o[0])),
                 fe.to_sf_l4.register_forward_hook(keep("inter.lsp_l4", lambda o: o[0])),
                 fe.register_forward_hook(features),
                 csr.refine_module.offset_conv.register_forward_hook(keep("inter.csr_offset", lambda o: o[0])),
                 csr.refine_module.offset_conv.register_forward_hook(keep("inter.csr_modulation", lambda o: o[1]))]
        out["output.disp_lsp_csr"] = csr(left, right, None)
        for hk in hooks:
            hk.remove()
        out["output.disp_lsp_dsr"] = build("dsr")(left, right, None)
        out["output.disp_lsp"] = build("none")(left, right, None)
        out["inter.pred3"] = out["output.disp_lsp"]
    out.update(inter)

    train = build("csr").train()
    preds = {}
    from networks import submodule
    original = submodule.DisparityRegression.forward

    def recording(self, x):
        y = original(self, x)
        preds["train.pred%d" % (len(preds) + 1) if len(preds) < 3 else "train.predr"] = y.detach()
        return y
    submodule.DisparityRegression.forward = recording
    loss1, loss2 = train(left, right, gt)
    submodule.DisparityRegression.forward = original
    total = 0.1 * loss1 + loss2
    total.backward()
    out.update(preds)
    out["loss.loss1"], out["loss.loss2"], out["loss.total"] = loss1.detach(), loss2.detach(), total.detach()
    params = dict(train.named_parameters())
    for name in GRAD_PARAMS:
        out["grad." + name] = params[name].grad
    write_safetensors(args.output, out)
    print("wrote %s (%d tensors)" % (args.output, len(out)))


if __name__ == "__main__":
    main()
