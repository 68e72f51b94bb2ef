# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The parameter maps' figures: critical altitude, peak amplification, regime, oscillatory."""


import numpy as np

from yaw_predictor.plotting import pyplot
from yaw_predictor.prediction.maps.sweep import PARAMETERS
from yaw_predictor.theory.kernels import TRUST_LIMIT

_REGIME_COLOURS = {
    'convergent': '#1a9850', 'divergent': '#d73027', 'non-oscillatory': '#7f7f7f',
    'convergent->divergent': '#fdae61', 'divergent->convergent': '#74add1',
    'mixed': '#8c510a',
}
UNTRUSTED_LABEL = f'approximation not trusted here (wkb_delta_max > {TRUST_LIMIT:g})'


def _label(sweep):
    return f'{sweep.name} ({PARAMETERS[sweep.name].rsplit(", ", 1)[-1]})'


def _edges(v):
    v = np.asarray(v, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _amplification_norm(values):
    from matplotlib import colors
    finite = values[np.isfinite(values) & (values > 0)]
    if not len(finite):
        return colors.LogNorm(0.5, 2.0)
    top = max(float(finite.max()), 1.0 / float(finite.min()), 1.05)
    return colors.LogNorm(1.0 / top, top)


class _Plotter:
    """Draw the map panels on matplotlib axes (2-D maps or 1-D line plots)."""

    def __init__(self, result):
        self.r = result
        g = result.grid
        self.varying = [k for k, sw in enumerate(g.sweeps) if len(sw.values) > 1] or [0]
        self.two_d = len(self.varying) == 2
        self.untrusted = ~result.columns['trusted'].reshape(g.shape)

    def _field(self, key):
        return np.asarray(self.r.columns[key]).reshape(self.r.grid.shape)

    def _line_x(self, field):
        k = self.varying[0]
        sw = self.r.grid.sweeps[k]
        take = [slice(None) if a == k else 0 for a in range(len(self.r.grid.shape))]
        return sw, np.asarray(field)[tuple(take)]

    def _hatch(self, ax, handles):
        from matplotlib.patches import Patch
        g = self.r.grid
        if not self.untrusted.any():
            return
        if self.two_d:
            sx, sy = g.sweeps
            ones = np.ma.masked_where(~self.untrusted.T, np.ones(self.untrusted.T.shape))
            ax.pcolor(_edges(sx.values), _edges(sy.values), ones, facecolor='none',
                      edgecolor='none', hatch='///', hatchcolor='0.15', linewidth=0)
        else:
            sw, bad = self._line_x(self.untrusted)
            e = _edges(sw.values)
            for i in np.nonzero(bad)[0]:
                ax.axvspan(e[i], e[i + 1], facecolor='none', edgecolor='none',
                           hatch='///', hatchcolor='0.15', linewidth=0)
        handles.append(Patch(facecolor='none', edgecolor='0.15', hatch='///',
                             label=UNTRUSTED_LABEL))

    def _finish(self, ax, handles, title):
        g = self.r.grid
        ax.set_title(title, fontsize=10)
        if self.two_d:
            ax.set_xlabel(_label(g.sweeps[0]))
            ax.set_ylabel(_label(g.sweeps[1]))
        else:
            ax.set_xlabel(_label(g.sweeps[self.varying[0]]))
        if handles:
            ax.legend(handles=handles, fontsize=7, loc='upper left',
                      bbox_to_anchor=(0.0, -0.16), frameon=False)

    def _mesh(self, ax, z, **kw):
        sx, sy = self.r.grid.sweeps
        return ax.pcolormesh(_edges(sx.values), _edges(sy.values), z.T, **kw)

    def _grey(self, ax, mask, vmax, label, handles):
        """Shade `mask` in one grey (1 on a Greys scale of 0..vmax) and add its legend."""
        from matplotlib import colormaps
        from matplotlib.patches import Patch
        if mask.any():
            self._mesh(ax, np.ma.masked_where(~mask, np.ones(mask.shape)), cmap='Greys',
                       vmin=0, vmax=vmax)
            handles.append(Patch(facecolor=colormaps['Greys'](1.0 / vmax), label=label))

    def critical_altitude(self, ax):
        z = self._field('critical_altitude_m') / 1000.0
        none = ~np.isfinite(z)
        handles = []
        if self.two_d:
            self._grey(ax, none, 4.0, 'none: no critical density on the path', handles)
            if (~none).any():
                m = self._mesh(ax, np.ma.masked_invalid(z), cmap='viridis')
                ax.figure.colorbar(m, ax=ax, label='critical altitude, km')
        else:
            sw, y = self._line_x(z)
            ax.plot(sw.values, y, '.-', color='tab:blue')
            nx = sw.values[~np.isfinite(y)]
            if len(nx):
                ax.plot(nx, np.zeros(len(nx)), 'x', color='0.3', clip_on=False,
                        label='none: no critical density on the path')
                handles = ax.get_legend_handles_labels()[0][-1:]
            ax.set_ylabel('critical altitude, km')
            ax.set_ylim(bottom=0)
        self._hatch(ax, handles)
        self._finish(ax, handles, 'Critical altitude (envelope stops converging)')

    def peak_amplification(self, ax):
        z = self._field('peak_amplification')
        # Where the motion is not oscillatory the "bounds" are exponential growth, not
        # an oscillation's envelope (kernels.oscillatory): shown apart, off the scale.
        non = self._field('non_oscillatory_fraction') > 0
        zo = np.where(non, np.nan, z)
        norm = _amplification_norm(zo)
        handles = []
        if self.two_d:
            self._grey(ax, non, 2.5, 'not oscillatory somewhere on the path (no envelope)',
                       handles)
            m = self._mesh(ax, np.ma.masked_invalid(zo), cmap='RdBu_r', norm=norm)
            ax.figure.colorbar(m, ax=ax, label='peak upper bound / initial yaw')
            sx, sy = self.r.grid.sweeps
            if np.isfinite(zo).any() and np.nanmin(zo) < 1.0 < np.nanmax(zo):
                ax.contour(sx.values, sy.values, zo.T, levels=[1.0], colors='k',
                           linewidths=0.8)
        else:
            sw, y = self._line_x(zo)
            ax.semilogy(sw.values, y, '.-', color='tab:red')
            ax.axhline(1.0, color='k', linewidth=0.6)
            ax.set_ylabel('peak upper bound / initial yaw')
        self._hatch(ax, handles)
        self._finish(ax, handles, 'Peak yaw amplification over the coast')

    def regime(self, ax):
        from matplotlib import colors
        from matplotlib.patches import Patch
        z = self._field('regime_overall')
        cats = [c for c in _REGIME_COLOURS if np.any(z == c)]
        cats += sorted(set(np.unique(z)) - set(cats))
        code = np.zeros(z.shape)
        for i, c in enumerate(cats):
            code[z == c] = i
        palette = [_REGIME_COLOURS.get(c, '#984ea3') for c in cats]
        handles = [Patch(facecolor=p, label=c) for c, p in zip(cats, palette)]
        if self.two_d:
            self._mesh(ax, code, cmap=colors.ListedColormap(palette),
                       vmin=-0.5, vmax=len(cats) - 0.5)
        else:
            sw, y = self._line_x(code)
            ax.scatter(sw.values, y, c=[palette[int(i)] for i in y], s=14)
            ax.set_yticks(range(len(cats)), cats, fontsize=7)
            ax.set_ylim(-0.5, len(cats) - 0.5)
        self._hatch(ax, handles)
        self._finish(ax, handles, 'Regime along the coast (Table 1, from the envelope)')

    def oscillatory(self, ax):
        z = self._field('non_oscillatory_fraction')
        handles = []
        if self.two_d:
            m = self._mesh(ax, z, cmap='Greys', vmin=0.0, vmax=max(float(z.max()), 0.01))
            ax.figure.colorbar(m, ax=ax, label='fraction of the path not oscillatory')
            sx, sy = self.r.grid.sweeps
            if 0 < z.max() and z.min() == 0:
                ax.contour(sx.values, sy.values, (z > 0).T.astype(float), levels=[0.5],
                           colors='tab:red', linewidths=1.0)
        else:
            sw, y = self._line_x(z)
            ax.plot(sw.values, y, '.-', color='0.2')
            ax.set_ylabel('fraction of the path not oscillatory')
            ax.set_ylim(bottom=0)
        self._hatch(ax, handles)
        self._finish(ax, handles, 'Where the motion stops being oscillatory')


PLOTS = ('critical_altitude', 'peak_amplification', 'regime', 'oscillatory')


def plot_maps(result, out_dir, dpi=100):
    """Write one PNG per panel of PLOTS and overview.png (all four); return the paths."""
    plt = pyplot()

    pl = _Plotter(result)
    paths = []
    for name in PLOTS:
        fig, ax = plt.subplots(figsize=(6.4, 5.2), layout='constrained')
        getattr(pl, name)(ax)
        p = f'{out_dir}/{name}.png'
        fig.savefig(p, dpi=dpi)
        plt.close(fig)
        paths.append(p)
    fig, axes = plt.subplots(2, 2, figsize=(12, 10), layout='constrained')
    for name, ax in zip(PLOTS, axes.ravel()):
        getattr(pl, name)(ax)
    fig.suptitle(f'{result.case_name}: {result.grid.size} cases', fontsize=11)
    p = f'{out_dir}/overview.png'
    fig.savefig(p, dpi=dpi)
    plt.close(fig)
    paths.append(p)
    return paths
