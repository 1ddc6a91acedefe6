"""The case parameters of sph2p as data, and their validation: the one table every other list of
parameters is generated from (``tools/gen_params.py``: the Fortran ``case_t``, its checks, the
namelist, the array layout of the API, the docs and the case files' default comments).

Every parameter of the namelist group ``&sph2p`` has its type, default, unit, meaning and allowed
values here. Types: ``real`` (float64), ``int`` (int32), ``bool`` (Fortran logical), ``str``. A
string with ``choices`` is an *option*: the core holds it as an integer code, its 1-based index in
``choices`` (``KERNEL_WENDLAND = 1``). Array parameters (``block_*``) have ``length`` 16 and are
indexed from 1, as in Fortran.

The API of the core takes a case as two flat arrays (:func:`to_arrays`): ``rv`` (float64, every
real, arrays expanded, in table order) and ``iv`` (int32: ints, logicals as 0/1, options as their
codes, in table order). :data:`INFO`, :data:`PROFILE` and :data:`FAILURES` name the entries of the
core's ``info`` and ``prof`` outputs and its failure kinds.

Nothing here needs the compiled core; the particle counts come from it (``sph2p.case``).
"""

from __future__ import annotations

import ast
import difflib
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from .constants import CONST, CONSTANTS
from .errors import CaseError, MemoryLimitError

__all__ = [
    "BY_NAME",
    "CONST",
    "CONSTANTS",
    "FAILURES",
    "INFO",
    "NBLOCKS",
    "NTABLE",
    "NVERTICES",
    "NI",
    "NR",
    "PARAMS",
    "PROFILE",
    "RULES",
    "Rule",
    "Param",
    "check_rules",
    "coerce",
    "defaults",
    "from_arrays",
    "parse_assignment",
    "parse_value",
    "suggest",
    "to_arrays",
    "validate",
]

NBLOCKS = 16
"""Number of geometry blocks a case can hold (length of the ``block_*`` and ``solid_*`` arrays)."""
NVERTICES = 64
"""Number of polygon vertices a case can hold (length of the ``vertex_*`` arrays)."""

NTABLE = 256
"""Number of samples of the motion tables a case can hold (length of the ``table_*`` arrays)."""

MAX_PARTICLES = 2**31 - 1
"""Particle counts are int32 in the core."""

NAME_CHARS = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_.+-"
"""The characters of a case's ``name`` (it names files), for Python's check and the core's."""
_NAME_RE = re.compile("^[" + re.escape(NAME_CHARS) + "]{1,64}$")


@dataclass(frozen=True)
class Param:
    """One case parameter.

    ``lo``/``hi`` bound the value (``lo_open``/``hi_open``: the bound itself is excluded);
    ``choices`` lists the allowed values of a string or integer parameter; ``length`` is 0 for a
    scalar and the array length otherwise.
    """

    name: str
    kind: str  # 'real', 'int', 'bool', 'str'
    default: Any
    unit: str
    doc: str
    group: str
    length: int = 0
    choices: tuple = ()
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    also: tuple = ()
    """Values allowed besides the range (e.g. ``-1`` = automatic)."""
    flen: int = 0
    """Fortran character length of a free string (one without ``choices``)."""
    auto: bool = False
    """The default means "automatic": the core fills in the value it uses (resolved case)."""
    prefix: str = ""
    """Prefix of the Fortran constants of a string option (default: the name in capitals)."""
    extra: dict = field(default_factory=dict, compare=False, hash=False)

    @property
    def is_option(self) -> bool:
        """A string with ``choices``: the core holds it as an integer code (1-based index)."""
        return self.kind == "str" and bool(self.choices)

    def code(self, value: str) -> int:
        """The core's integer code of option value ``value`` (its 1-based index in ``choices``)."""
        return self.choices.index(value) + 1

    def constants(self) -> list[tuple[str, int, str]]:
        """The Fortran named constants of an option: ``[(KERNEL_WENDLAND, 1, 'wendland'), ...]``."""
        pre = self.prefix or self.name.upper()
        return [
            (f"{pre}_{(c or 'none').upper()}", k, c) for k, c in enumerate(self.choices, start=1)
        ]

    @property
    def type_name(self) -> str:
        """Type as written in the docs: ``real``, ``int(16)``, ``str``..."""
        return f"{self.kind}({self.length})" if self.length else self.kind

    def allowed(self) -> str:
        """Human description of the allowed values, e.g. ``'> 0'`` or ``"one of 'a', 'b'"``."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "bool":
            return ".true. or .false."
        lo = None if self.lo is None else _fmt_num(self.lo)
        hi = None if self.hi is None else _fmt_num(self.hi)
        if self.also:
            alts = " or ".join(_fmt_num(a) for a in self.also)
            return f"{alts} or {replace(self, also=()).allowed()}"
        if lo is not None and hi is not None:
            lop = "<" if self.lo_open else "<="
            hip = "<" if self.hi_open else "<="
            return f"{lo} {lop} value {hip} {hi}"
        if lo is not None:
            return f"{'>' if self.lo_open else '>='} {lo}"
        if hi is not None:
            return f"{'<' if self.hi_open else '<='} {hi}"
        if self.kind == "str":
            return "a string"
        return "a finite number" if self.kind == "real" else "an integer"


def _fmt_num(v: float) -> str:
    return str(int(v)) if float(v).is_integer() and abs(v) < 1e15 else repr(v)


def _p(name, kind, default, unit, doc, group, **kw) -> Param:
    return Param(name, kind, default, unit, doc, group, **kw)


_B = NBLOCKS
# fmt: off
PARAMS: tuple[Param, ...] = (
    # --- run
    _p('name', 'str', 'case', '-', 'case name, stored in the output', 'run', flen=64),
    _p('dx', 'real', 0.02, 'm', 'initial particle spacing', 'run', lo=0.0, lo_open=True),
    _p('t_end', 'real', 1.0, 's', 'simulated end time', 'run', lo=0.0, lo_open=True),
    _p('dt_out', 'real', 0.05, 's', 'interval between output frames', 'run', lo=0.0, lo_open=True),
    # --- numerics
    _p('scheme', 'str', 'paper', '-',
       "'paper': the paper's artificial-viscosity WCSPH (with sph2p's walls, filter and gradient "
       "correction); 'riemann': low-dissipation Riemann-solver fluxes (Zhang, Hu & Adams 2017; "
       "two-phase Riemann problem of Rezavand, Zhang & Hu 2020)",
       'numerics', choices=('paper', 'riemann')),
    _p('integrator', 'str', 'symplectic', '-',
       "'symplectic' (kick-drift-kick velocity Verlet, one force evaluation per step) or "
       "'predictor_corrector' (Monaghan 1989 as in SPHysics, two evaluations per step, the "
       "paper's)",
       'numerics', choices=('predictor_corrector', 'symplectic')),
    _p('time_stepping', 'str', 'single', '-',
       "'single': one step size from the CFL, force and viscous limits; 'dual': dual-criteria "
       "time stepping (Zhang, Rezavand & Hu 2020)",
       'numerics', choices=('single', 'dual'), prefix='STEPPING'),
    _p('cfl_advective', 'real', 0.25, '-',
       'advective step dt_ad = cfl_advective * h / max|v| (dual stepping)',
       'numerics', lo=0.0, hi=1.0, lo_open=True),
    _p('neighbour_skin', 'real', 0.25, 'h',
       'neighbour lists keep pairs within 2h + skin and are rebuilt when a particle has moved '
       'more than skin/2',
       'numerics', lo=0.0, hi=2.0),
    _p('h_over_dx', 'real', 1.3, '-',
       'smoothing length h = h_over_dx * dx',
       'numerics', lo=0.8, hi=3.0),
    _p('kernel', 'str', 'wendland', '-',
       "'wendland' (Wendland C2) or 'cubic' (cubic spline)",
       'numerics', choices=('wendland', 'cubic')),
    _p('gravity', 'real', 9.81, 'm/s^2',
       'gravitational acceleration, acting in -y',
       'numerics', lo=0.0),
    _p('body_force_x', 'real', 0.0, 'm/s^2',
       'uniform body force per unit mass along x on every fluid particle, e.g. the mean pressure '
       'gradient that drives a periodic channel; unlike gravity it is not balanced by a '
       "hydrostatic pressure in the walls' ghost layers",
       'numerics'),
    _p('body_force_y', 'real', 0.0, 'm/s^2',
       'uniform body force per unit mass along y (see body_force_x)',
       'numerics'),
    _p('cfl', 'real', 0.0, '-',
       'Courant number of the variable time step (0 = automatic: 0.3 for the symplectic '
       'integrator, 0.2 for the predictor-corrector)',
       'numerics', lo=0.0, hi=1.0, auto=True),
    _p('shepard_every', 'int', 30, 'steps',
       'per-phase density filter every N steps (0 = off)',
       'numerics', lo=0),
    _p('density_filter', 'str', 'mls', '-',
       "per-phase density filter: 'mls' (first order, keeps hydrostatic profiles at walls and "
       "interfaces) or 'shepard' (zeroth order, the paper's)",
       'numerics', choices=('mls', 'shepard'), prefix='FILTER'),
    _p('density_diffusion', 'str', 'none', '-',
       "'delta': delta-SPH density diffusion (Molteni & Colagrossi 2009, hydrostatic correction "
       "of Fourtakas et al. 2019), per phase; 'none': off",
       'numerics', choices=('none', 'delta'), prefix='DIFFUSION'),
    _p('delta', 'real', 0.1, '-',
       'coefficient of the density diffusion term',
       'numerics', lo=0.0, hi=1.0),
    _p('riemann_eta', 'real', 3.0, '-',
       'dissipation limiter of the Riemann solver (beta = min(eta max(dU,0)/c, 1))',
       'numerics', lo=0.0),
    _p('xsph', 'real', 0.0, '-',
       'XSPH coefficient (0 = off, 0.5 typical; same-phase neighbours)',
       'numerics', lo=0.0, hi=1.0),
    _p('transport_velocity', 'bool', False, '-',
       'move particles with the transport velocity v + dt/2 a_b, a_b the acceleration of a '
       'uniform background pressure (Adami, Hu & Adams 2013, without their A-term), which keeps '
       'the particles ordered in shear flows (Taylor-Green vortex); for confined or periodic '
       'flows: at a free surface it pushes particles out; excludes xsph',
       'numerics'),
    _p('background_pressure', 'real', 0.0, 'Pa',
       'background pressure p_b of the transport velocity in water (0 = automatic: 5 rho0_water '
       'c0_water^2); air uses p_b rho0_air c0_air^2/(rho0_water c0_water^2)',
       'numerics', lo=0.0, auto=True),
    _p('air_transport', 'real', 0.0, '-',
       'transport velocity of the air alone (water moves with v): background pressure p_b = '
       'air_transport rho0_air c0_air^2 (0 = off; 0.2 keeps a closed tank\'s air against its '
       'lid with scheme \'riemann\'); not with transport_velocity (which moves both phases); '
       'excludes xsph',
       'numerics', lo=0.0),
    _p('alpha', 'real', -1.0, '-',
       'Monaghan artificial viscosity coefficient of water-water pairs (< 0 = automatic: 0.05 '
       "for scheme 'paper' without laminar viscosity, 0 otherwise)",
       'numerics', lo=0.0, also=(-1.0,), auto=True),
    _p('alpha_air', 'real', -1.0, '-',
       'artificial viscosity of pairs with an air particle, damps the light phase (< 0 = '
       "automatic: 0.3 for scheme 'paper' without laminar viscosity, 0 otherwise)",
       'numerics', lo=0.0, also=(-1.0,), auto=True),
    _p('grad_correction', 'bool', True, '-',
       'divide kernel gradients by their first moment on the initial lattice (0.974 for Wendland '
       'at h = 1.3 dx), removing a 2.6 % bias of every gradient',
       'numerics'),
    _p('laminar', 'bool', False, '-',
       'add laminar viscosity (Morris, Fox & Zhu 1997) with mu_water / mu_air',
       'numerics'),
    # --- fluids
    _p('mu_water', 'real', 0.001, 'Pa s',
       'dynamic viscosity of water (laminar option)',
       'fluids', lo=0.0),
    _p('mu_air', 'real', 1.8e-05, 'Pa s',
       'dynamic viscosity of air (laminar option)',
       'fluids', lo=0.0),
    _p('rho0_water', 'real', 1000.0, 'kg/m^3',
       'reference density of water',
       'fluids', lo=0.0, lo_open=True),
    _p('rho0_air', 'real', 1.0, 'kg/m^3',
       'reference density of air',
       'fluids', lo=0.0, lo_open=True),
    _p('gamma_water', 'real', 7.0, '-', 'Tait exponent of water', 'fluids', lo=1.0),
    _p('gamma_air', 'real', 1.4, '-', 'Tait exponent of air', 'fluids', lo=1.0),
    _p('c0_water', 'real', 0.0, 'm/s',
       'numerical sound speed of water (0 = c0_factor*sqrt(gravity*h_ref))',
       'fluids', lo=0.0, auto=True),
    _p('c0_factor', 'real', 10.0, '-',
       'c0_water = c0_factor*sqrt(g*h_ref) when c0_water = 0',
       'fluids', lo=0.0, lo_open=True),
    _p('c0_air', 'real', 0.0, 'm/s',
       'numerical sound speed of air (0 = c0_air_factor*c0_water)',
       'fluids', lo=0.0, auto=True),
    _p('c0_air_factor', 'real', 0.0, '-',
       "c0_air = c0_air_factor*c0_water when c0_air = 0 (0 = automatic: 5 for scheme 'paper', "
       "1 for 'riemann', one sound speed)",
       'fluids', lo=0.0, auto=True),
    _p('h_ref', 'real', 0.0, 'm',
       "reference (still-water) depth: sets c0 and the wall force's depth factor (0 = "
       'highest water particle above the bottom)',
       'fluids', lo=0.0, auto=True),
    _p('ambient_pressure', 'real', 0.0, 'Pa',
       "scheme 'riemann': gauge pressure of the surroundings, added to the pressure of every pair "
       'and wall ghost in the momentum equation of both phases, so a closed tank\'s soft '
       'one-sound-speed air is held at a positive pressure and fills any space it leaves, instead '
       'of opening a void behind it as at a free surface (p = 0). A constant cancels where the '
       'particles are ordered, but pushes them where they are not, 1000 times harder in air than '
       'in water: keep it small against rho0_air c0_air^2 and leave it 0 where surface tension '
       "matters (100 Pa spoils a 1 cm drop's Laplace jump of 7 Pa); 25 Pa in dam_break_wall; "
       "scheme 'paper' (the paper's method, 25 times stiffer air) does not use it (0 = off)",
       'fluids', lo=0.0),
    # --- interface
    _p('interface_model', 'str', 'both', '-',
       "'none', 'grenier', 'surface_tension' or 'both' (two-phase scenes only)",
       'interface', choices=('none', 'grenier', 'surface_tension', 'both'), prefix='IFACE'),
    _p('air_pressure_form', 'str', 'sum', '-',
       "pressure gradient of air particles: 'sum' (p_j + p_i, symmetric, as for water) or "
       "'difference' (p_j - p_i, zero-order consistent; unstable for a submerged bubble)",
       'interface', choices=('difference', 'sum'), prefix='PRESSURE'),
    _p('interface_eps', 'real', 0.08, '-',
       'coefficient of the Grenier / Monaghan-Rafiee interface pressure term',
       'interface', lo=0.0),
    _p('sigma', 'real', 0.072, 'N/m',
       'surface tension coefficient (CSF, Morris 2000)',
       'interface', lo=0.0),
    _p('csf_weight', 'str', 'particle', '-',
       "CSF force of particle i: 'particle': sigma kappa_i n_i / rho_i with the colour gradient "
       "n_i (Morris 2000, the paper's); 'pair_density': each different-phase pair's colour jump "
       'weighted by 2 rho_i/(rho_i + rho_j) (the density-weighted interface colour of Adami, Hu '
       '& Adams 2010), so the force acts on the heavy side of a 1000:1 interface instead of '
       'accelerating the light side 1000 times more',
       'interface', choices=('particle', 'pair_density'), prefix='CSF'),
    _p('curvature', 'str', 'shepard', '-',
       "curvature -div n of the CSF: 'shepard': the divergence of the unit normals over the "
       "neighbours with a valid normal, divided by their kernel sum (Morris 2000); "
       "'reproducing': divided by their moment sum |r| |grad W| V / 2 instead (Adami, Hu & Adams "
       "2010), exact for a linear normal field on a truncated support",
       'interface', choices=('shepard', 'reproducing'), prefix='CURV'),
    _p('normal_eps', 'real', 0.01, '-',
       'normals with abs(n) < normal_eps/h are discarded (Morris 2000)',
       'interface', lo=0.0, lo_open=True),
    # --- concentration
    _p('concentration', 'bool', False, '-',
       'carry a concentration C with convection-diffusion',
       'concentration'),
    _p('diffusivity', 'real', 0.001, 'm^2/s',
       'diffusivity D of C in water',
       'concentration', lo=0.0),
    _p('diffusivity_air', 'real', -1.0, 'm^2/s',
       'diffusivity of C in air (< 0 = same as diffusivity)',
       'concentration'),
    _p('conc_c0', 'real', 1.0, '-',
       'peak of the initial Gaussian C = c0 exp(-r^2/(2 sigma0^2))',
       'concentration'),
    _p('conc_x0', 'real', 0.0, 'm', 'centre x of the initial Gaussian', 'concentration'),
    _p('conc_y0', 'real', 0.0, 'm', 'centre y of the initial Gaussian', 'concentration'),
    _p('conc_sigma0', 'real', 0.1, 'm',
       'width of the initial Gaussian',
       'concentration', lo=0.0, lo_open=True),
    _p('conc_phase', 'int', 0, '-',
       'initial C only in this phase: 0 all fluid, 1 water, 2 air',
       'concentration', choices=(0, 1, 2)),
    # --- tank
    _p('tank_width', 'real', 1.0, 'm',
       'tank spans 0 <= x <= tank_width',
       'tank', lo=0.0, lo_open=True),
    _p('tank_height', 'real', 1.0, 'm',
       'tank spans 0 <= y <= tank_height',
       'tank', lo=0.0, lo_open=True),
    _p('wall_left', 'bool', True, '-', 'wall at x = 0', 'tank'),
    _p('wall_right', 'bool', True, '-', 'wall at x = tank_width', 'tank'),
    _p('wall_bottom', 'bool', True, '-', 'wall at y = 0', 'tank'),
    _p('wall_top', 'bool', True, '-', 'wall at y = tank_height', 'tank'),
    _p('wall_spacing', 'real', 0.5, 'dx',
       'spacing of wall particles along a wall, in units of dx',
       'tank', lo=0.05, lo_open=True, hi=1.0),
    _p('wall_model', 'str', 'ghost', '-',
       "'ghost' (repulsive force plus ghost layers with hydrostatic pressure behind the walls) "
       "or 'repulsive' (Monaghan & Kos 1999 force only, the paper's)",
       'tank', choices=('ghost', 'repulsive'), prefix='WALL'),
    _p('wall_slip', 'str', 'no_slip', '-',
       "laminar viscosity at walls: 'no_slip' (wall velocity 0) or 'free_slip' (no shear stress)",
       'tank', choices=('no_slip', 'free_slip'), prefix='WALL'),
    _p('lid_velocity', 'real', 0.0, 'm/s',
       'the older name of wall_velocity_top (give one of them): velocity along +x of the top wall',
       'tank'),
    *(_p(f'wall_slip_{w}', 'str', 'wall_slip', '-',
         f"laminar viscosity at the {w} wall: 'no_slip', 'free_slip' or 'wall_slip' (as wall_slip)",
         'tank', choices=('wall_slip', 'no_slip', 'free_slip'), prefix=f'SLIP_{w.upper()}')
      for w in ('left', 'right', 'bottom', 'top')),
    *(_p(f'wall_velocity_{w}', 'real', 0.0, 'm/s',
         f'tangential velocity of the {w} wall, along +{ax} (Couette flow, a lid-driven cavity), '
         f'seen by the laminar viscosity at a no-slip wall',
         'tank')
      for w, ax in (('left', 'y'), ('right', 'y'), ('bottom', 'x'), ('top', 'x'))),
    _p('periodic_x', 'bool', False, '-',
       'periodic in x (then wall_left = wall_right = .false.)', 'tank'),
    _p('periodic_y', 'bool', False, '-',
       'periodic in y (then wall_bottom = wall_top = .false.)', 'tank'),
    _p('fill_air', 'bool', False, '-',
       'lattice sites inside the tank not covered by a block become air',
       'tank'),
    # --- blocks
    _p('block_shape', 'str', '', '-',
       "'rect' or 'circle' ('' = unused); later blocks overwrite earlier ones",
       'blocks', length=_B, choices=('', 'rect', 'circle'), prefix='SHAPE'),
    _p('block_phase', 'int', 1, '-', '1 water, 2 air', 'blocks', length=_B, choices=(1, 2)),
    _p('block_x0', 'real', 0.0, 'm', 'rect: left edge; circle: centre x', 'blocks', length=_B),
    _p('block_y0', 'real', 0.0, 'm', 'rect: bottom edge; circle: centre y', 'blocks', length=_B),
    _p('block_x1', 'real', 0.0, 'm', 'rect: right edge', 'blocks', length=_B),
    _p('block_y1', 'real', 0.0, 'm', 'rect: top edge', 'blocks', length=_B),
    _p('block_r', 'real', 0.0, 'm', 'circle: radius', 'blocks', length=_B, lo=0.0),
    _p('block_eps', 'real', 0.0, '-',
       'circle: relative amplitude of a boundary perturbation, r(theta) = block_r (1 + block_eps '
       'cos(block_mode theta)), theta from the +x axis (0 = a circle)',
       'blocks', length=_B, lo=-0.9, hi=0.9),
    _p('block_mode', 'int', 2, '-',
       'circle: mode number n of the perturbation block_eps (2 = an elliptic deformation)',
       'blocks', length=_B, lo=1),
    # --- solids: walls of any shape, at rest or moving with a prescribed law
    _p('solid_shape', 'str', '', '-',
       "a wall of any shape inside the tank ('' = unused): 'polygon' (closed, the vertices "
       "vertex_x/y(solid_first .. solid_last)), 'polyline' (open, the same vertices; the fluid is "
       "on the left of the path from the first vertex to the last, the solid on its right), 'rect' "
       "(solid_x0 .. solid_x1 x solid_y0 .. solid_y1) or 'circle' (centre solid_x0, solid_y0, "
       "radius solid_r). A solid is at least 4h thick where fluid lies on both sides",
       'solids', length=_B, choices=('', 'polygon', 'polyline', 'rect', 'circle'), prefix='SOLID'),
    _p('solid_first', 'int', 0, '-', 'polygon, polyline: index of the first vertex',
       'solids', length=_B, lo=0, hi=NVERTICES),
    _p('solid_last', 'int', 0, '-', 'polygon, polyline: index of the last vertex',
       'solids', length=_B, lo=0, hi=NVERTICES),
    _p('solid_x0', 'real', 0.0, 'm', 'rect: left edge; circle: centre x', 'solids', length=_B),
    _p('solid_y0', 'real', 0.0, 'm', 'rect: bottom edge; circle: centre y', 'solids', length=_B),
    _p('solid_x1', 'real', 0.0, 'm', 'rect: right edge', 'solids', length=_B),
    _p('solid_y1', 'real', 0.0, 'm', 'rect: top edge', 'solids', length=_B),
    _p('solid_r', 'real', 0.0, 'm', 'circle: radius', 'solids', length=_B, lo=0.0),
    _p('solid_hollow', 'bool', False, '-',
       'polygon, rect, circle: the fluid is inside (a container) instead of outside (an obstacle)',
       'solids', length=_B),
    _p('solid_motion', 'str', 'fixed', '-',
       "'fixed'; 'ramp': the velocity (solid_u, solid_v) and the rotation rate solid_omega about "
       "(solid_xc, solid_yc), reached linearly over solid_ramp from solid_t0 and held until "
       "solid_t1 (a gate, a piston); 'sine': the displacement (solid_ax, solid_ay) sin(2 pi "
       "(t - solid_t0)/solid_period) and the rotation solid_atheta sin(...) about (solid_xc, "
       "solid_yc) from solid_t0 on (a wavemaker, a tank in sway or roll); 'table': the samples "
       "table_t, table_x, table_y, table_theta (solid_table_first .. solid_table_last; a measured "
       "gate or piston law, `sph2p motion-table` turns a CSV into them): the displacement from "
       "the first sample and the rotation about (solid_xc, solid_yc), a C1 cubic through the "
       "samples (velocity continuous, at rest at both ends), held before and after them",
       'solids', length=_B, choices=('fixed', 'ramp', 'sine', 'table'), prefix='MOTION'),
    _p('solid_u', 'real', 0.0, 'm/s', "ramp: velocity along x", 'solids', length=_B),
    _p('solid_v', 'real', 0.0, 'm/s', "ramp: velocity along y", 'solids', length=_B),
    _p('solid_omega', 'real', 0.0, 'rad/s', "ramp: rotation rate, counter-clockwise",
       'solids', length=_B),
    _p('solid_t0', 'real', 0.0, 's', 'ramp, sine: time the motion starts', 'solids', length=_B,
       lo=0.0),
    _p('solid_t1', 'real', 1.0e30, 's', 'ramp: time the motion stops', 'solids', length=_B,
       lo=0.0),
    _p('solid_ramp', 'real', 0.0, 's',
       'ramp: time to reach the full velocity (0 = at once)', 'solids', length=_B, lo=0.0),
    _p('solid_ax', 'real', 0.0, 'm', 'sine: amplitude of the displacement along x',
       'solids', length=_B),
    _p('solid_ay', 'real', 0.0, 'm', 'sine: amplitude of the displacement along y',
       'solids', length=_B),
    _p('solid_atheta', 'real', 0.0, 'rad', 'sine: amplitude of the rotation, counter-clockwise',
       'solids', length=_B),
    _p('solid_period', 'real', 1.0, 's', 'sine: period', 'solids', length=_B, lo=0.0,
       lo_open=True),
    _p('solid_xc', 'real', 0.0, 'm', 'ramp, sine: x of the centre of rotation at t = 0',
       'solids', length=_B),
    _p('solid_yc', 'real', 0.0, 'm', 'ramp, sine: y of the centre of rotation at t = 0',
       'solids', length=_B),
    _p('solid_table_first', 'int', 0, '-', 'table: index of the first sample (table_*)',
       'solids', length=_B, lo=0, hi=NTABLE),
    _p('solid_table_last', 'int', 0, '-', 'table: index of the last sample', 'solids',
       length=_B, lo=0, hi=NTABLE),
    _p('table_t', 'real', 0.0, 's', 'time of a motion-table sample (increasing over a solid\'s '
       'samples)', 'table', length=NTABLE, lo=0.0),
    _p('table_x', 'real', 0.0, 'm', 'x of the solid at a motion-table sample (its displacement '
       'is counted from the first sample)', 'table', length=NTABLE),
    _p('table_y', 'real', 0.0, 'm', 'y of the solid at a motion-table sample', 'table',
       length=NTABLE),
    _p('table_theta', 'real', 0.0, 'rad', 'rotation at a motion-table sample, counter-clockwise '
       'about (solid_xc, solid_yc)', 'table', length=NTABLE),
    _p('vertex_x', 'real', 0.0, 'm', 'x of a polygon or polyline vertex (solid_first, solid_last)',
       'vertices', length=NVERTICES),
    _p('vertex_y', 'real', 0.0, 'm', 'y of a polygon or polyline vertex', 'vertices',
       length=NVERTICES),
    # --- guards
    _p('rho_min_ratio', 'real', 0.5, '-',
       'guard: rho/rho0 (air: rho over its initial density) below this stops the run',
       'guards', lo=0.0, hi=1.0, lo_open=True, hi_open=True),
    _p('rho_max_ratio', 'real', 1.5, '-',
       'guard: rho/rho0 (air: rho over its initial density) above this stops the run; with '
       "scheme 'riemann' the air's bound is 1 + (rho_max_ratio - 1) max(1, (5 c0_water/c0_air)^2), "
       "the same pressure as for the 'paper' air at c0_air = 5 c0_water",
       'guards', lo=1.0, lo_open=True),
    # --- probes (post-processing of the output frames: sph2p.probes; the core ignores them)
    _p('probe_kind', 'str', '', '-',
       "'pressure': a pressure sensor at (probe_x, probe_y), the mean over its face of the "
       "Shepard-normalised kernel interpolation of p (Pa); 'gauge': a free-surface gauge, the "
       "height (m) of the surface of phase probe_phase on the vertical line x = probe_x; '' = "
       "unused; 'force_x', 'force_y': the force per unit width (N/m) the fluid's pressure puts on "
       "solid probe_solid, the integral of p over its surface; 'moment': its moment (N) about "
       "(probe_x, probe_y), counter-clockwise positive. "
       'Read at every output frame into the output\'s /probes (sph2p probes FILE)',
       'probes', length=_B, choices=('', 'pressure', 'gauge', 'force_x', 'force_y', 'moment'),
       prefix='PROBE'),
    _p('probe_x', 'real', 0.0, 'm',
       'pressure: x of the sensor centre; gauge: the x of the vertical line it reads '
       '(0 <= probe_x <= tank_width)',
       'probes', length=_B),
    _p('probe_y', 'real', 0.0, 'm',
       'pressure: y of the sensor centre (0 <= probe_y <= tank_height); gauge: unused',
       'probes', length=_B),
    _p('probe_size', 'real', 0.0, 'm',
       'pressure: diameter of the sensor face, along the nearest tank wall (0 = a point); '
       'the face is sampled every dx/2 or closer; gauge: unused',
       'probes', length=_B, lo=0.0),
    _p('probe_phase', 'int', 1, '-',
       'gauge: whose surface it reports, 1 water, 2 air; pressure: unused',
       'probes', length=_B, choices=(1, 2)),
    _p('probe_solid', 'int', 0, '-',
       'pressure: the solid the sensor moves with (its probe_x, probe_y and face are where they '
       'are at t = 0: a sensor in the wall of a rolling tank), 0 = fixed in space; force_x, '
       'force_y, moment: the solid (1 or more) whose load it reads (the moment\'s point moves with '
       'it)',
       'probes', length=_B, lo=0, hi=NBLOCKS),
)
# fmt: on

BY_NAME: dict[str, Param] = {p.name: p for p in PARAMS}


# --------------------------------------------------------------------- rules across parameters


@dataclass(frozen=True)
class Rule:
    """A rule across parameters: where ``when`` holds and ``need`` does not, the case is refused
    with ``param = value: why``. Declared once here; :func:`check_rules` evaluates it for Python
    and ``tools/gen_params.py`` writes it into the core's ``rules_check`` (sph2p_params.f90), so
    both entry points give the same verdict with the same words.

    Conditions are Python expressions over the scalar parameters: names, option values as strings
    (``scheme == 'riemann'``), numbers, ``and``, ``or``, ``not``, one comparison at a time,
    parentheses, and ``set(name)``: the value differs from the default (only for parameters
    without an automatic default, whose resolved value differs from the default by design).
    """

    param: str
    when: str
    need: str
    why: str


SIDES: tuple[str, ...] = ("left", "right", "bottom", "top")
"""The four walls of the tank, in the core's order."""


def _no_slip(w: str) -> str:
    return (
        f"(wall_slip_{w} == 'no_slip' or (wall_slip_{w} == 'wall_slip' and wall_slip == 'no_slip'))"
    )


_ANY_WALL = "(wall_left or wall_right or wall_bottom or wall_top)"
_TV = "(transport_velocity or air_transport > 0)"
_NO_EFFECT = "has no effect"

RULES: tuple[Rule, ...] = (
    Rule(
        "periodic_x",
        "periodic_x",
        "not wall_left and not wall_right",
        "a periodic x axis has no side walls (set wall_left = wall_right = .false.)",
    ),
    Rule(
        "periodic_y",
        "periodic_y",
        "not wall_bottom and not wall_top",
        "a periodic y axis has no bottom or top wall (set wall_bottom = wall_top = .false.)",
    ),
    Rule(
        "lid_velocity",
        "lid_velocity != 0",
        "wall_velocity_top == 0",
        "lid_velocity is the older name of wall_velocity_top: give one of them",
    ),
    *(
        Rule(
            name,
            f"{name} != 0",
            f"wall_{w} and laminar and wall_model == 'ghost' and {_no_slip(w)}",
            f"a moving {w} wall needs wall_{w} = .true., laminar = .true., wall_model = "
            f"'ghost' and no slip there (wall_slip_{w} or wall_slip = 'no_slip'): it acts "
            "through the laminar viscosity of the no-slip ghost layers",
        )
        for w, name in (*((w, f"wall_velocity_{w}") for w in SIDES), ("top", "lid_velocity"))
    ),
    *(
        Rule(
            f"wall_slip_{w}",
            f"wall_slip_{w} != 'wall_slip'",
            f"laminar and wall_{w} and wall_model == 'ghost'",
            f"{_NO_EFFECT} without laminar = .true., wall_{w} = .true. and wall_model = 'ghost' "
            "(the condition acts through the laminar viscosity of the ghost layers)",
        )
        for w in SIDES
    ),
    Rule(
        "wall_slip",
        "wall_slip == 'free_slip'",
        "laminar",
        f"{_NO_EFFECT} without laminar = .true. (the artificial viscosity sees every wall as "
        "free-slip)",
    ),
    Rule(
        "air_transport",
        "air_transport > 0",
        "not transport_velocity",
        "transport_velocity = .true. already moves the air with the transport velocity "
        "(set air_transport = 0)",
    ),
    Rule(
        "xsph",
        "xsph > 0",
        f"not {_TV}",
        "the transport velocity (transport_velocity or air_transport) excludes xsph: both "
        "correct the drift velocity (set xsph = 0)",
    ),
    Rule(
        "wall_model",
        f"{_TV} and {_ANY_WALL}",
        "wall_model == 'ghost'",
        "the transport velocity with walls needs wall_model = 'ghost' (the ghost layers "
        "complete the kernel support that the background pressure acts on)",
    ),
    Rule(
        "ambient_pressure",
        "ambient_pressure > 0",
        "scheme == 'riemann'",
        f"{_NO_EFFECT} in scheme 'paper' (its air, five times stiffer, needs none): set "
        "scheme = 'riemann' or ambient_pressure = 0",
    ),
    Rule(
        "ambient_pressure",
        "ambient_pressure > 0",
        "(wall_left or periodic_x) and (wall_right or periodic_x) and (wall_bottom or periodic_y)"
        " and (wall_top or periodic_y)",
        "needs a closed tank, a wall or a periodic axis on every side (a free surface would be "
        "pushed out)",
    ),
    Rule(
        "ambient_pressure",
        f"ambient_pressure > 0 and {_ANY_WALL}",
        "wall_model == 'ghost'",
        "with walls needs wall_model = 'ghost' (the ghost layers carry it to the walls)",
    ),
    Rule(
        "density_diffusion",
        "density_diffusion == 'delta'",
        "scheme == 'paper'",
        f"{_NO_EFFECT} in scheme 'riemann' (its Riemann flux diffuses the density itself)",
    ),
    Rule(
        "delta",
        "set(delta)",
        "density_diffusion == 'delta'",
        f"{_NO_EFFECT} without density_diffusion = 'delta'",
    ),
    Rule(
        "riemann_eta",
        "set(riemann_eta)",
        "scheme == 'riemann'",
        f"{_NO_EFFECT} without scheme = 'riemann'",
    ),
    Rule(
        "air_pressure_form",
        "set(air_pressure_form)",
        "scheme == 'paper'",
        f"{_NO_EFFECT} in scheme 'riemann' (a pair's pressure is its Riemann problem's)",
    ),
    Rule(
        "csf_weight",
        "set(csf_weight)",
        "sigma > 0 and (interface_model == 'surface_tension' or interface_model == 'both')",
        f"{_NO_EFFECT} without surface tension (sigma > 0, interface_model 'surface_tension' "
        "or 'both')",
    ),
    Rule(
        "curvature",
        "set(curvature)",
        "sigma > 0 and (interface_model == 'surface_tension' or interface_model == 'both')",
        f"{_NO_EFFECT} without surface tension (sigma > 0, interface_model 'surface_tension' "
        "or 'both')",
    ),
    Rule(
        "cfl_advective",
        "set(cfl_advective)",
        "time_stepping == 'dual'",
        f"{_NO_EFFECT} without time_stepping = 'dual'",
    ),
    *(
        Rule(n, f"set({n})", "laminar", f"{_NO_EFFECT} without laminar = .true.")
        for n in ("mu_water", "mu_air")
    ),
    *(
        Rule(n, f"set({n})", "concentration", f"{_NO_EFFECT} without concentration = .true.")
        for n in (
            "diffusivity",
            "diffusivity_air",
            "conc_c0",
            "conc_x0",
            "conc_y0",
            "conc_sigma0",
            "conc_phase",
        )
    ),
)
"""Every rule across parameters (the geometry of blocks and the lattice are checked apart)."""


_RULE_NODES = (
    ast.Expression,
    ast.BoolOp,
    ast.And,
    ast.Or,
    ast.UnaryOp,
    ast.Not,
    ast.Compare,
    ast.Eq,
    ast.NotEq,
    ast.Lt,
    ast.LtE,
    ast.Gt,
    ast.GtE,
    ast.Name,
    ast.Load,
    ast.Constant,
    ast.Call,
)


def rule_tree(text: str) -> ast.Expression:
    """The parsed condition ``text`` of a :class:`Rule`, checked against the rule language."""
    tree = ast.parse(text, mode="eval")
    for node in ast.walk(tree):
        if not isinstance(node, _RULE_NODES):
            raise ValueError(f"rule {text!r}: {type(node).__name__} is not in the rule language")
        if isinstance(node, ast.Compare) and len(node.ops) != 1:
            raise ValueError(f"rule {text!r}: one comparison at a time")
        if isinstance(node, ast.Call):
            args = node.args
            ok = isinstance(node.func, ast.Name) and node.func.id == "set" and len(args) == 1
            if not ok or not isinstance(args[0], ast.Name):
                raise ValueError(f"rule {text!r}: only set(name) is a call")
            if BY_NAME[args[0].id].auto:
                raise ValueError(f"rule {text!r}: set() of a parameter with an automatic default")
        if isinstance(node, ast.Name) and node.id != "set":
            p = BY_NAME.get(node.id)
            if p is None or p.length:
                raise ValueError(f"rule {text!r}: {node.id} is not a scalar parameter")
    return tree


def _rule_eval(node: ast.AST, params: Mapping[str, Any]) -> Any:
    if isinstance(node, ast.Expression):
        return _rule_eval(node.body, params)
    if isinstance(node, ast.BoolOp):
        vals = (_rule_eval(v, params) for v in node.values)
        return all(vals) if isinstance(node.op, ast.And) else any(vals)
    if isinstance(node, ast.UnaryOp):
        return not _rule_eval(node.operand, params)
    if isinstance(node, ast.Compare):
        a, b = _rule_eval(node.left, params), _rule_eval(node.comparators[0], params)
        op = node.ops[0]
        if isinstance(op, ast.Eq):
            return a == b
        if isinstance(op, ast.NotEq):
            return a != b
        if isinstance(op, ast.Lt):
            return a < b
        if isinstance(op, ast.LtE):
            return a <= b
        if isinstance(op, ast.Gt):
            return a > b
        return a >= b
    if isinstance(node, ast.Call):
        name = node.args[0].id  # type: ignore[attr-defined]
        return params[name] != BY_NAME[name].default
    if isinstance(node, ast.Name):
        return params[node.id]
    return node.value  # type: ignore[attr-defined]


_RULE_TREES: tuple[tuple[Rule, ast.Expression, ast.Expression], ...] = tuple(
    (r, rule_tree(r.when), rule_tree(r.need)) for r in RULES
)


def show_value(p: Param, v: Any) -> str:
    """A value as a case file writes it (``.true.``, ``'paper'``, ``0.5``)."""
    if p.kind == "bool":
        return ".true." if v else ".false."
    if p.kind == "str":
        return f"'{v}'"
    return repr(v)


def check_rules(params: Mapping[str, Any]) -> None:
    """Refuse a case that breaks one of :data:`RULES` (the first, in table order)."""
    for r, when, need in _RULE_TREES:
        if _rule_eval(when, params) and not _rule_eval(need, params):
            v = params[r.param]
            raise CaseError(
                f"{r.param} = {show_value(BY_NAME[r.param], v)}: {r.why}", param=r.param, value=v
            )


ALIASES: dict[str, str] = {
    "air": "fill_air = value; air = true also closes the tank with wall_top = true",
}
"""Override-only names (not namelist parameters) accepted by :meth:`sph2p.Case.set`."""


def defaults() -> dict[str, Any]:
    """Every parameter at its default (arrays as lists of length 16), in table order."""
    return {p.name: ([p.default] * p.length if p.length else p.default) for p in PARAMS}


# ----------------------------------------------------------------------------- the API's arrays


def _layout(kinds: tuple[str, ...]) -> dict[str, int]:
    out, k = {}, 1
    for p in PARAMS:
        if p.kind in kinds and not (p.kind == "str" and not p.choices):
            out[p.name] = k
            k += p.length or 1
    return out


RV: dict[str, int] = _layout(("real",))
"""1-based index of each real parameter's (first) element in ``rv`` (the core's ``RV_*``)."""
IV: dict[str, int] = _layout(("int", "bool", "str"))
"""1-based index of each int, logical and option in ``iv`` (the core's ``IV_*``)."""
NR: int = sum(BY_NAME[n].length or 1 for n in RV)
"""Length of ``rv``."""
NI: int = sum(BY_NAME[n].length or 1 for n in IV)
"""Length of ``iv``."""
IN_ARRAYS = frozenset(RV) | frozenset(IV)
"""The parameters the core receives (all but free strings such as ``name``)."""


def to_arrays(params: Mapping[str, Any]):
    """The case as the core's ``(rv, iv)``: float64[NR] and int32[NI] (options as codes)."""
    import numpy as np

    rv = np.zeros(NR, dtype=np.float64)
    iv = np.zeros(NI, dtype=np.int32)
    for name, k in RV.items():
        v = params[name]
        rv[k - 1 : k - 1 + (BY_NAME[name].length or 1)] = v
    for name, k in IV.items():
        p = BY_NAME[name]
        vals = params[name] if p.length else [params[name]]
        iv[k - 1 : k - 1 + len(vals)] = [p.code(v) if p.is_option else int(v) for v in vals]
    return rv, iv


def from_arrays(rv, iv, params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` with every value the arrays hold replaced by theirs (e.g. the core's resolved
    values); free strings (``name``) are kept from ``params``."""
    out = {k: (list(v) if isinstance(v, list) else v) for k, v in params.items()}
    for name, k in RV.items():
        n = BY_NAME[name].length
        out[name] = [float(x) for x in rv[k - 1 : k - 1 + n]] if n else float(rv[k - 1])
    for name, k in IV.items():
        p = BY_NAME[name]

        def conv(x, p=p):
            x = int(x)
            if p.is_option:
                return p.choices[x - 1]
            return bool(x) if p.kind == "bool" else x

        out[name] = [conv(x) for x in iv[k - 1 : k - 1 + p.length]] if p.length else conv(iv[k - 1])
    return out


# ----------------------------------------------------------------------------- the core's outputs

# fmt: off
INFO: tuple[tuple[str, str], ...] = (
    ("steps", "steps taken by this call"),
    ("dt_last", "last time step, s"),
    ("dt_min", "smallest time step of this call, s (0 if no step)"),
    ("dt_max", "largest time step of this call, s"),
    ("max_speed", "largest fluid speed at the end, m/s"),
    ("max_density_error", "max abs(rho/rho0 - 1) over the fluid at the end"),
    ("c0_water", "sound speed of water, m/s"),
    ("c0_air", "sound speed of air, m/s"),
    ("h", "smoothing length, m"),
    ("kinetic_energy", "kinetic energy of the fluid at the end, J/m"),
    ("n_fluid", "number of fluid particles"),
    ("fail_kind", "0 none, else the failure's code in FAILURES (1-based)"),
    ("fail_step", "the step that failed (the arrays hold the state before it), 0 none"),
    ("fail_particle", "1-based index of the failing particle in the caller's arrays, 0 none"),
    ("fail_phase", "phase of that particle (1 water, 2 air), 0 none"),
    (
        "evaluations",
        "force evaluations of this call (one per symplectic step, two per predictor-corrector "
        "step)",
    ),
    (
        "list_builds",
        "neighbour-list builds of this call (at its start and whenever a particle moved skin/2)",
    ),
)
"""The entries of the core's ``info`` array (1-based, in this order): name, meaning."""

PROFILE: tuple[tuple[str, str], ...] = (
    ("neighbours", "sorting particles into cells and building the neighbour lists"),
    ("forces", ("the evaluation's particle loop (pressure, viscosity, continuity, interface term, "
                "concentration, ghosts, walls) and the symplectic continuity pass")),
    ("surface_tension", "interface normals"),
    ("filter", "density filter"),
    ("integration", "updates, time step, equation of state, guards"),
)
"""The entries of the core's ``prof`` array (seconds per part), in this order: name, what."""

FAILURES: tuple[tuple[str, str, str], ...] = (
    ("nan", "state", "x, y, u, v, rho or conc is NaN or Inf"),
    ("density", "density", "rho/rho0 outside [rho_min_ratio, rho_max_ratio]"),
    ("domain", "position", "a particle left the domain"),
    ("wall", "position", "a particle went through a wall"),
    ("time_step", "dt", "the time step collapsed"),
)
"""Failure kinds of a run (code = 1-based index): name, the quantity that failed, meaning."""
# fmt: on


def suggest(name: str, candidates: Iterable[str] | None = None) -> str:
    """``" (did you mean 'x'?)"`` for the nearest candidate name, or ``""``."""
    pool = list(BY_NAME) + list(ALIASES) if candidates is None else list(candidates)
    close = difflib.get_close_matches(name.lower(), pool, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def unknown_name_error(name: str) -> CaseError:
    """The error for a parameter name that is not in the table."""
    return CaseError(
        f"unknown parameter '{name}'{suggest(name)}; `sph2p params CASE` lists them",
        param=name,
        value=None,
    )


# ----------------------------------------------------------------------------- type conversion

_TRUE = {"true", ".true.", "t", ".t.", "yes", "y", "on", "1"}
_FALSE = {"false", ".false.", "f", ".f.", "no", "n", "off", "0"}


def parse_value(p: Param, text: str) -> Any:
    """Convert one scalar value written as text (the CLI's ``--set``) to ``p``'s type."""
    s = text.strip()
    where = f"{p.name} = {text!r}"
    if p.kind == "str":
        if len(s) >= 2 and s[0] == s[-1] and s[0] in "'\"":
            s = s[1:-1]
        return s
    if p.kind == "bool":
        low = s.lower()
        if low in _TRUE:
            return True
        if low in _FALSE:
            return False
        raise CaseError(f"{where}: expected a logical (true/false)", param=p.name, value=text)
    if p.kind == "int":
        try:
            return int(s)
        except ValueError:
            raise CaseError(
                f"{where}: expected an integer, {p.allowed()}", param=p.name, value=text
            ) from None
    try:
        return float(s.replace("d", "e").replace("D", "e"))
    except ValueError:
        raise CaseError(f"{where}: expected a real number", param=p.name, value=text) from None


def coerce(p: Param, value: Any, *, index: int | None = None) -> Any:
    """Check ``value`` against ``p``'s type and range; return it normalised.

    ``index`` is the 1-based array index being set, for messages. Strings are converted by
    :func:`parse_value` (so ``'0.02'`` is accepted for a real). Raises :class:`CaseError`.
    """
    label = p.name if index is None else f"{p.name}({index})"
    if isinstance(value, str) and p.kind != "str":
        value = parse_value(p, value)
    shown = repr(value)
    if isinstance(value, int) and len(shown) > 40:  # 10**400: 401 digits tell a reader nothing
        shown = f"{shown[:12]}...({len(shown)} characters)"
    where = f"{label} = {shown}"
    if p.kind == "str":
        if not isinstance(value, str):
            raise CaseError(f"{where}: expected a string", param=p.name, value=value)
        value = value.strip()
        if p.choices:
            value = value.lower()
        if p.name == "name" and not _NAME_RE.match(value):
            raise CaseError(
                f"{where}: expected 1 to 64 characters among letters, digits and _ . + -",
                param=p.name,
                value=value,
            )
    elif p.kind == "bool":
        if not isinstance(value, bool):
            if type(value).__name__ == "bool_":  # numpy bool
                value = bool(value)
            else:
                raise CaseError(
                    f"{where}: expected a logical (.true./.false.)", param=p.name, value=value
                )
    elif p.kind == "int":
        if isinstance(value, bool) or not _is_integer(value):
            raise CaseError(
                f"{where}: expected an integer, {p.allowed()}", param=p.name, value=value
            )
        value = int(value)
        if not -(2**31) <= value < 2**31:
            raise CaseError(f"{where}: does not fit a 32-bit integer", param=p.name, value=value)
    else:  # real
        if isinstance(value, bool) or not _is_real(value):
            raise CaseError(f"{where}: expected a real number", param=p.name, value=value)
        try:
            value = float(value)
        except OverflowError:  # an int beyond the float range (10**400)
            raise CaseError(
                f"{where}: expected a finite number (beyond the range of float64)",
                param=p.name,
                value=None,
            ) from None
        if not math.isfinite(value):
            raise CaseError(f"{where}: expected a finite number", param=p.name, value=value)
    if p.choices and value not in p.choices:
        raise CaseError(f"{where}: expected {p.allowed()}", param=p.name, value=value)
    if p.kind in ("real", "int") and not _in_range(p, value):
        unit = "" if p.unit in ("-", "") else f" ({p.unit})"
        raise CaseError(f"{where}: must be {p.allowed()}{unit}", param=p.name, value=value)
    return value


def _is_integer(v: Any) -> bool:
    try:
        import numpy as np

        if isinstance(v, np.integer):
            return True
    except ImportError:  # pragma: no cover
        pass
    return isinstance(v, int)


def _is_real(v: Any) -> bool:
    try:
        import numpy as np

        if isinstance(v, (np.floating, np.integer)):
            return True
    except ImportError:  # pragma: no cover
        pass
    return isinstance(v, (int, float))


def _in_range(p: Param, v: float) -> bool:
    if v in p.also:
        return True
    if p.lo is not None and (v < p.lo or (p.lo_open and v == p.lo)):
        return False
    return not (p.hi is not None and (v > p.hi or (p.hi_open and v == p.hi)))


_ASSIGN_RE = re.compile(
    r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\(\s*([^)]*)\s*\))?\s*=(.*)$", re.DOTALL
)


def parse_assignment(text: str) -> tuple[str, int | None, list[str]]:
    """Split a ``NAME=VALUE`` override (as given to ``--set``).

    Returns ``(name, index, values)``: ``index`` is the 1-based array index of ``NAME(I)=V`` or
    ``None``; ``values`` holds the comma-separated items (one for a scalar). Raises CaseError.
    """
    m = _ASSIGN_RE.match(text)
    if not m:
        raise CaseError(f"override {text!r}: expected NAME=VALUE (e.g. dx=0.02)", value=text)
    name, idx, rhs = m.group(1).lower(), m.group(2), m.group(3)
    index = None
    if idx is not None:
        try:
            index = int(idx)
        except ValueError:
            raise CaseError(
                f"override {text!r}: the index of {name} must be one integer, e.g. {name}(2)=...",
                param=name,
                value=text,
            ) from None
    rhs = rhs.strip()
    if rhs == "":
        raise CaseError(f"override {text!r}: no value given for {name}", param=name, value=text)
    values = split_values(rhs)
    return name, index, values


def split_values(rhs: str) -> list[str]:
    """Split on commas outside quotes."""
    out, cur, quote = [], [], None
    for ch in rhs:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
            cur.append(ch)
        elif ch == ",":
            out.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    out.append("".join(cur))
    return out


def set_value(params: dict, name: str, value: Any, index: int | None = None) -> None:
    """Assign ``value`` to ``params[name]`` in place, with type and range checks.

    For an array parameter: ``index`` (1-based) sets one element; a list/tuple sets elements
    ``index, index+1, ...`` (from 1 when ``index`` is None), leaving the others as they are; a dict
    ``{i: v}`` sets elements by 1-based index; a scalar without index sets element 1 (as Fortran
    does for ``name = v``).
    """
    p = BY_NAME.get(name)
    if p is None:
        raise unknown_name_error(name)
    if not p.length:
        if index is not None and index != 1:
            raise CaseError(
                f"{name}({index}): {name} is a scalar, not an array", param=name, value=value
            )
        if isinstance(value, (list, tuple)):
            if len(value) != 1:
                raise CaseError(
                    f"{name} = {list(value)!r}: {name} takes one value, not a list",
                    param=name,
                    value=value,
                )
            value = value[0]
        params[name] = coerce(p, value)
        return
    arr = list(params[name])
    if isinstance(value, Mapping):
        items = list(value.items())
    else:
        seq = list(value) if isinstance(value, (list, tuple)) else [value]
        start = 1 if index is None else index
        items = [(start + k, v) for k, v in enumerate(seq)]
    for i, v in items:
        if isinstance(i, bool) or not _is_integer(i) or not 1 <= int(i) <= p.length:
            raise CaseError(
                f"{name}({i}): index out of range, {name} has elements 1..{p.length}",
                param=name,
                value=v,
            )
        if v is None:  # f90nml's placeholder for an element not given
            continue
        arr[int(i) - 1] = coerce(p, v, index=int(i))
    params[name] = arr


# ----------------------------------------------------------------------------- whole-case checks


def validate(params: Mapping[str, Any]) -> None:
    """Check every value and the rules across parameters that need no lattice.

    Assumes each value already passed :func:`coerce`. Raises :class:`CaseError` naming the
    parameter, the value and what is allowed; :class:`MemoryLimitError` when even the tank's
    lattice bound exceeds the core's int32 particle index. The lattice itself (particles per block,
    counts) is the core's: :meth:`sph2p.Case.validate` asks it.
    """
    for p in PARAMS:  # defensive: every value typed and in range
        if p.length:
            if len(params[p.name]) != p.length:
                raise CaseError(f"{p.name}: expected {p.length} elements", param=p.name)
            for i, v in enumerate(params[p.name], start=1):
                coerce(p, v, index=i)
        else:
            coerce(p, params[p.name])
    W, H, dx = params["tank_width"], params["tank_height"], params["dx"]
    if dx > min(W, H):
        raise CaseError(
            f"dx = {dx!r}: must be smaller than the tank (tank_width = {W!r}, "
            f"tank_height = {H!r} m)",
            param="dx",
            value=dx,
        )
    check_rules(params)
    slack = 1e-9 * max(W, H)
    for k, shape in enumerate(params["block_shape"]):
        if not shape:
            continue
        i = k + 1
        x0, y0 = params["block_x0"][k], params["block_y0"][k]
        if shape == "rect":
            x1, y1 = params["block_x1"][k], params["block_y1"][k]
            if not x1 > x0:
                raise CaseError(
                    f"block_x1({i}) = {x1!r}: must be > block_x0({i}) = {x0!r} (rect {i})",
                    param="block_x1",
                    value=x1,
                )
            if not y1 > y0:
                raise CaseError(
                    f"block_y1({i}) = {y1!r}: must be > block_y0({i}) = {y0!r} (rect {i})",
                    param="block_y1",
                    value=y1,
                )
            for nm, v, top in (
                ("block_x0", x0, W),
                ("block_x1", x1, W),
                ("block_y0", y0, H),
                ("block_y1", y1, H),
            ):
                if v < -slack or v > top + slack:
                    dim = "tank_width" if nm[-2] == "x" else "tank_height"
                    raise CaseError(
                        f"{nm}({i}) = {v!r}: block {i} must lie inside the tank, "
                        f"0 <= value <= {dim} = {top!r} m",
                        param=nm,
                        value=v,
                    )
        else:
            r0 = params["block_r"][k]
            r = r0 * (1.0 + abs(params["block_eps"][k]))  # the largest radius of the boundary
            if not r0 > 0:
                raise CaseError(
                    f"block_r({i}) = {r0!r}: circle {i} needs a radius > 0 m",
                    param="block_r",
                    value=r0,
                )
            for nm, c, top in (("block_x0", x0, W), ("block_y0", y0, H)):
                if c - r < -slack or c + r > top + slack:
                    dim = "tank_width" if nm[-2] == "x" else "tank_height"
                    raise CaseError(
                        f"{nm}({i}) = {c!r}: circle {i} (radius {r!r} m) must lie inside the "
                        f"tank, {r!r} <= value <= {dim} - radius = {top - r!r} m",
                        param=nm,
                        value=c,
                    )
    if not params["rho_min_ratio"] < 1.0 < params["rho_max_ratio"]:  # pragma: no cover
        raise CaseError("rho_min_ratio < 1 < rho_max_ratio is required", param="rho_min_ratio")
    if not params["fill_air"] and not any(params["block_shape"]):
        raise CaseError(
            "block_shape: no block is defined and fill_air = .false., so the case has no "
            "fluid particle; set block_shape(1) = 'rect' (or 'circle') or fill_air = .true.",
            param="block_shape",
            value=None,
        )
    n = particle_bound(params)
    if n > MAX_PARTICLES:
        raise MemoryLimitError(
            f"dx = {dx!r}: about {n:.3g} particles, more than the core's limit of "
            f"{MAX_PARTICLES} (int32); increase dx",
            param="dx",
            value=dx,
        )


def particle_bound(params: Mapping[str, Any]) -> float:
    """An upper bound of the particle count: every lattice site of the tank plus four walls."""
    nx = params["tank_width"] / params["dx"]
    ny = params["tank_height"] / params["dx"]
    return nx * ny + 2 * (nx + ny) / params["wall_spacing"] + 4


# ----------------------------------------------------------------------------- pair-loop variants


@dataclass(frozen=True)
class LoopAxis:
    """One compile-time choice of the pair loops: the first value is the default.

    ``test`` is the Fortran condition on the model ``m`` that selects the second value; ``lines``
    gives, per value, the declarations the instantiating subroutine adds before the body (use
    renames or named constants); ``tag`` the fragment of the variant's name for the second value.
    """

    name: str
    test: str
    lines: tuple[tuple[str, ...], tuple[str, ...]]
    tag: str


@dataclass(frozen=True)
class LoopPass:
    """One pass over the particles and their neighbour lists, compiled once per variant.

    ``decls`` declare the dummy arguments ``args`` of the pass (the body declares them as well);
    ``axes`` are the choices the pass is instantiated for (every combination); ``limited`` names
    an axis whose second value is compiled only where every other axis but those of
    ``limited_with`` is at its default (the plain loop: cheaper, rarely needed elsewhere); a scene
    that selects it elsewhere runs the variant at the axis' default value. ``kernel`` lists the
    kernel functions the body calls (``fac``, ``w``: renamed ``kfac``, ``kw``; ``{wendland}`` in an
    axis line stands for them).
    """

    name: str
    module: str
    body: str
    args: str
    decls: tuple[str, ...]
    axes: tuple[str, ...]
    kernel: tuple[str, ...]
    limited: str = ""
    limited_with: tuple[str, ...] = ()


LOOP_AXES: dict[str, LoopAxis] = {
    a.name: a
    for a in (
        LoopAxis(
            "scheme",
            "m%scheme == SCHEME_RIEMANN",
            (
                ("logical, parameter :: riemann = .false.",),
                ("logical, parameter :: riemann = .true.",),
            ),
            "riemann",
        ),
        LoopAxis(
            "kernel",
            "m%kern == KERNEL_CUBIC",
            (("use sph2p_kernel, only: {wendland}",), ("use sph2p_kernel, only: {cubic}",)),
            "cubic",
        ),
        LoopAxis(
            "periodic",
            "m%periodic",
            (
                ("use sph2p_model, only: px => pd_plain, py => pd_plain",),
                ("use sph2p_model, only: px => pdx_periodic, py => pdy_periodic",),
            ),
            "per",
        ),
        LoopAxis(
            "tv",
            "m%tvf",
            (("logical, parameter :: tv = .false.",), ("logical, parameter :: tv = .true.",)),
            "tv",
        ),
        LoopAxis(
            "plain",
            "plain_scene(m)",
            (
                ("logical, parameter :: general = .true.",),
                ("logical, parameter :: general = .false.",),
            ),
            "plain",
        ),
    )
}
"""The compile-time choices of the pair loops (named constants or renamed procedures)."""

PLAIN_OFF: tuple[str, ...] = ("st_on", "grenier_on", "laminar", "xsph_on", "delta_on", "conc_on")
"""The model switches of the options the plain force loop is compiled without (``plain_scene``)."""

LOOP_PASSES: tuple[LoopPass, ...] = (
    LoopPass(
        "forces",
        "sph2p_forces",
        "sph2p_forces_body.inc",
        "m, s",
        ("type(model_t), intent(in) :: m", "type(state_t), intent(inout) :: s"),
        ("scheme", "kernel", "periodic", "tv", "plain"),
        ("fac", "w"),
        limited="plain",
        limited_with=("scheme",),
    ),
    LoopPass(
        "continuity",
        "sph2p_forces",
        "sph2p_continuity_body.inc",
        "m, s, dt",
        (
            "type(model_t), intent(in) :: m",
            "type(state_t), intent(inout) :: s",
            "real(dp), intent(in) :: dt",
        ),
        ("scheme", "kernel", "periodic"),
        ("fac",),
    ),
    LoopPass(
        "normals",
        "sph2p_surface",
        "sph2p_surface_body.inc",
        "m, s",
        ("type(model_t), intent(in) :: m", "type(state_t), intent(inout) :: s"),
        ("kernel", "periodic"),
        ("fac",),
    ),
    LoopPass(
        "filter",
        "sph2p_filter",
        "sph2p_filter_body.inc",
        "m, s, mls",
        (
            "type(model_t), intent(in) :: m",
            "type(state_t), intent(inout) :: s",
            "logical, intent(in) :: mls",
        ),
        ("kernel", "periodic"),
        ("w",),
    ),
)
"""Every pair loop of the core and the variants it is compiled in (tools/gen_params.py writes the
instantiations and their dispatch into ``fortran/<module>_variants.inc``)."""
