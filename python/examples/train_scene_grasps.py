#!/usr/bin/env python3
"""A small PyTorch training loop on a dexfarm dataset: a PointNet-style classifier of scene
grasps (the partial cloud in the wrist frame and the joints → class 0 collision / 1 negative /
2 positive), trained on the `train` scenes and scored on the `test` scenes.

    pip install './python[torch]'
    python python/examples/train_scene_grasps.py output/latest --epochs 5

It shows the loaders in use (two DataLoader workers, each reading its own shards); it is not
the farm's evaluator (that is PointNetGPD++ in the learn crate).
"""
import argparse

import torch
from torch import nn

import dexfarm
from dexfarm.torch import IterableSceneGraspDataset


class Classifier(nn.Module):
    def __init__(self, dof):
        super().__init__()
        self.points = nn.Sequential(nn.Linear(4, 64), nn.ReLU(), nn.Linear(64, 128), nn.ReLU())
        self.head = nn.Sequential(nn.Linear(128 + dof, 64), nn.ReLU(), nn.Linear(64, 3))

    def forward(self, cloud, target, q):
        x = torch.cat([cloud, target.float().unsqueeze(-1)], dim=-1)   # (B, P, 4): wrist frame, m
        feature = self.points(x).max(dim=1).values                     # (B, 128)
        return self.head(torch.cat([feature, q], dim=-1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--points", type=int, default=256)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    torch.manual_seed(a.seed)
    ds = dexfarm.open(a.dataset)
    hand = ds.hand_names[0]
    train = IterableSceneGraspDataset(ds, "train", hand=hand, points=a.points, frame="wrist", seed=a.seed)
    test = IterableSceneGraspDataset(ds, "test", hand=hand, points=a.points, frame="wrist", shuffle=False)
    dof = next(h["dof"] for h in ds.hands() if h["hand"] == hand)
    model = Classifier(dof)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    for epoch in range(a.epochs):
        train.set_epoch(epoch)
        total, n = 0.0, 0
        for b in torch.utils.data.DataLoader(train, batch_size=16, num_workers=a.workers):
            loss = nn.functional.cross_entropy(model(b["cloud"], b["target"], b["q"]), b["label"])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total, n = total + loss.item() * len(b["label"]), n + len(b["label"])
        with torch.no_grad():
            right, m = 0, 0
            for b in torch.utils.data.DataLoader(test, batch_size=64, num_workers=a.workers):
                right += int((model(b["cloud"], b["target"], b["q"]).argmax(-1) == b["label"]).sum())
                m += len(b["label"])
        print(f"epoch {epoch}: {n} training samples, loss {total / max(n, 1):.4f}; test accuracy {right}/{m}")


if __name__ == "__main__":
    main()
