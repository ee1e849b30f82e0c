"""The Transformer actor's training step in PyTorch eager, for the ratio against tch (same architecture as
nodes/learn/src/nets.rs, same sizes, batch 64, AdamW, grad clip 0.25). Prints one JSON line per size."""
import json
import sys
import time

import torch
from torch import nn

SIZES = {  # name: (context, d_model, layers, heads), as nodes/learn/benches/steps.rs
    "smoke": (10, 64, 2, 4),
    "cpu": (20, 128, 3, 1),
    "paper": (50, 256, 6, 8),
}


class Block(nn.Module):
    def __init__(self, d, h, p):
        super().__init__()
        self.h, self.p = h, p
        self.ln1, self.ln2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.qkv, self.proj = nn.Linear(d, 3 * d), nn.Linear(d, d)
        self.fc, self.out = nn.Linear(d, 4 * d), nn.Linear(4 * d, d)

    def forward(self, x, allowed):
        b, t, d = x.shape
        qkv = self.qkv(self.ln1(x)).view(b, t, 3, self.h, d // self.h).permute(2, 0, 3, 1, 4)
        p = self.p if self.training else 0.0
        a = nn.functional.scaled_dot_product_attention(qkv[0], qkv[1], qkv[2], attn_mask=allowed, dropout_p=p)
        a = a.permute(0, 2, 1, 3).reshape(b, t, d)
        x = x + nn.functional.dropout(self.proj(a), self.p, self.training)
        return x + nn.functional.dropout(self.out(nn.functional.gelu(self.fc(self.ln2(x)))), self.p, self.training)


class DT(nn.Module):
    def __init__(self, n, k, d, layers, h, p=0.1, tmax=200):
        super().__init__()
        self.e_r, self.e_o, self.e_a = nn.Linear(1, d), nn.Linear(n, d), nn.Linear(6, d)
        self.e_t = nn.Embedding(tmax + 1, d)
        self.ln, self.ln_out, self.head = nn.LayerNorm(d), nn.LayerNorm(d), nn.Linear(d, 6)
        self.blocks = nn.ModuleList(Block(d, h, p) for _ in range(layers))
        self.p = p

    def forward(self, r, o, a, ts, valid):
        b, k, _ = o.shape
        t = self.e_t(ts)
        x = torch.stack([self.e_r(r) + t, self.e_o(o) + t, self.e_a(a) + t], 2).reshape(b, 3 * k, -1)
        x = nn.functional.dropout(self.ln(x), self.p, self.training)
        t = 3 * k
        causal = torch.ones(t, t, dtype=torch.bool).tril().view(1, 1, t, t)
        real_keys = valid.repeat_interleave(3, 1).view(b, 1, 1, t)
        allowed = (causal & real_keys) | torch.eye(t, dtype=torch.bool).view(1, 1, t, t)
        for blk in self.blocks:
            x = blk(x, allowed)
        return torch.tanh(self.head(self.ln_out(x).view(b, k, 3, -1)[:, :, 1]))


def main():
    threads = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    for name, (k, d, layers, h) in SIZES.items():
        net = DT(35, k, d, layers, h)
        opt = torch.optim.AdamW(net.parameters(), lr=1e-4)
        r, o = torch.randn(64, k, 1), torch.randn(64, k, 35)
        a = torch.randn(64, k, 6).tanh()
        ts = torch.arange(k).view(1, k).repeat(64, 1)
        valid = torch.ones(64, k, dtype=torch.bool)
        times = []
        for i in range(8):
            t0 = time.perf_counter()
            loss = (net(r, o, a, ts, valid) - a).square().mean()
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(net.parameters(), 0.25)
            opt.step()
            if i:
                times.append(time.perf_counter() - t0)
        times.sort()
        print(json.dumps({"size": name, "step_ms": 1e3 * times[len(times) // 2]}))


if __name__ == "__main__":
    main()
