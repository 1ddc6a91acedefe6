!> sph2p_integrator: one run's time loop, with phi = (x, y, u, v, rho, C) and F = d phi/dt.
!> integrator = 'symplectic' (one force evaluation per step): kick-drift-kick velocity Verlet (Verlet
!> 1967; Leimkuhler & Reich 2004) in which the density moves with the positions:
!>   1. dt from the accelerations a^n carried from the previous step (CFL, force, viscous,
!>      capillary, diffusion limits; the sound speed from rho^n)
!>   2. kick, drift      v* = v^n + dt/2 a^n,  x^(n+1) = x^n + dt (v* + xsph^n)
!>      (transport_velocity: x^(n+1) = x^n + dt (v* + dt/2 a_b^n), a_b the background-pressure
!>      acceleration of the evaluation, carried in the XSPH slot; Adami, Hu & Adams 2013)
!>   3. continuity pass  rho^(n+1) = rho^n + dt drho(x^(n+1), v*),  C^(n+1) = C^n + dt dC(x^(n+1))
!>   4. force pass       a^(n+1) at (x^(n+1), v*, rho^(n+1))
!>   5. kick             v^(n+1) = v* + dt/2 a^(n+1)
!>   For the acoustic pair (rho, v) and for (x, v) this is Stormer-Verlet (symplectic,
!>   time-reversible; momentum conserved to round-off): the density is updated with the half-step
!>   velocity, never by an explicit Euler step of the velocity-like kind, which was measured to grow
!>   pressure noise tenfold in a dam break. The continuity pass costs about half an evaluation
!>   (same lists, no pressure or viscosity); with scheme 'paper' it moves rho and C and sets p, cs,
!>   vol in its own loop and hands its kernel factors to the force pass (sph2p_forces). A step is
!>   four parallel loops (drift with the displacement check, continuity, forces, kick with the
!>   guards and the next step's time-step reductions) when no filter pass follows it, and the sound
!>   speeds and volumes of rho^n are those of the last evaluation (recomputed only after a
!>   filter). a, xsph and mumax are carried to the next step, and
!>   across calls of the core through the caller's carry arrays, so a resumed run that is given them
!>   continues bit for bit.
!> integrator = 'predictor_corrector' (two evaluations per step; the paper's, Monaghan 1989 as in
!> SPHysics):
!>   1. rates F^n at the current state; dt from them
!>   2. predictor  phi^(n+1/2) = phi^n + dt/2 F^n
!>   3. rates F^(n+1/2) at the predicted state
!>   4. corrector  phi^(n+1/2) = phi^n + dt/2 F^(n+1/2);  phi^(n+1) = 2 phi^(n+1/2) - phi^n
!> Both: every shepard_every steps the per-phase density filter; then the guards.
!> time_stepping = 'dual' (Zhang, Rezavand & Hu 2020): the steps above are acoustic steps inside an
!> advective step dt_ad = cfl_advective h / max|v| (and the viscous, capillary and diffusion limits);
!> the surface-tension normals are computed once per advective step (they depend only on positions)
!> and the neighbour lists are rebuilt at its start.
!> What a step carries is one step_t: the domain of the guards, the current step size, and what the
!> last step left valid (the carried rates, the neighbour lists, the derived fields, the guards and
!> time-step reductions fused into the last kick); a session of the core (sph2p_run) keeps it, with
!> the state, from one call to the next. Each integrator is one procedure (step_symplectic,
!> step_pc), as are the time-step choice (choose_dt, time_step) and the guards (guards,
!> failure_kind).
!> The time step (Monaghan & Kos 1999; SPHysics guide eq. 2.11):
!>   dt = cfl * min( min_i sqrt(h/|a_i|), min_i h/(c_i + max_j |h v_ij.r_ij/(r_ij^2+eta^2)|) )
!> further capped by 0.125 h^2/nu (laminar), 0.25 sqrt(rho_air h^3/(2 pi sigma)) (CSF, Brackbill et al.
!> 1992) and 0.125 h^2/D (diffusion); only the phases and terms present enter, so an air-free scene is
!> not limited by the air's sound speed. Neighbour lists (sph2p_neighbours) are rebuilt at the start
!> of a call that asks for it (fresh: the driver asks at every output time, so a run resumed from a
!> frame builds them at the same steps as an uninterrupted one), after the state was replaced, and
!> whenever a particle has moved more than skin/2 since the last build. Guards
!> after every step: NaN/Inf, rho/rho0 (air: rho/rho_init, see guard_ratio) outside the band, a
!> particle outside the domain or through a wall; on failure the state of the last good step is kept.
module sph2p_integrator
  use, intrinsic :: ieee_arithmetic, only: ieee_is_finite
  use sph2p_kinds, only: dp, i8, pi, ERR_OK, ERR_CASE, ERR_SOLVER, ERR_ALLOC, MSG_LEN, phase_name, PHASE_AIR
  use sph2p_model, only: model_t, eos_pressure, eos_sound
  use sph2p_params, only: INTEGRATOR_SYMPLECTIC, SCHEME_RIEMANN
  use sph2p_state, only: state_t, state_alloc
  use sph2p_neighbours, only: grid_setup, sort_fluid, sort_walls, build_lists, max_displacement2
  use sph2p_forces, only: fluid_forces, continuity_rates
  use sph2p_surface, only: interface_normals
  use sph2p_filter, only: density_filter
  use sph2p_motion, only: solids_reset, solids_move, solids_moved
  use sph2p_comm, only: comm_t, EX_RATES, EX_CONT, EX_NORMALS, EX_RHO  ! decomposition hooks (serial: no-ops)
  ! info/prof layout and failure kinds: generated from the lists in python/sph2p/schema.py
  use sph2p_params, only: NPROF, NINFO, P_NEIGH => PROF_NEIGHBOURS, P_FORCE => PROF_FORCES, &
                          P_ST => PROF_SURFACE_TENSION, P_FILT => PROF_FILTER, &
                          P_INT => PROF_INTEGRATION, INFO_STEPS, INFO_DT_LAST, INFO_DT_MIN, INFO_DT_MAX, &
                          INFO_MAX_SPEED, INFO_MAX_DENSITY_ERROR, INFO_C0_WATER, INFO_C0_AIR, INFO_H, &
                          INFO_KINETIC_ENERGY, INFO_N_FLUID, INFO_FAIL_KIND, INFO_FAIL_PARTICLE, FAIL_NAN, &
                          FAIL_DENSITY, FAIL_DOMAIN, FAIL_WALL, FAIL_TIME_STEP, INFO_EVALUATIONS, &
                          INFO_LIST_BUILDS
  implicit none
  private
  public :: step_t, run_setup, run_prepare, run_advance, wtime

  !> The extra reach (in h) of a moving solid's ghost and wall lists (see rebuild).
  real(dp), parameter :: MOVER_MARGIN = 1.0_dp

  !> What the time loop carries from one step to the next, and, in a session, from one call to the
  !> next: the domain, the current step, the validity of what the last step left, and the call's
  !> accounting and failure.
  type :: step_t
    real(dp) :: xlo = 0, xhi = 0, ylo = 0, yhi = 0  ! domain of the guards and the cell grid (m)
    real(dp) :: skin = 0, rlist = 0   ! list skin and list radius 2h + skin (m)
    logical :: sym = .true.           ! the symplectic integrator (else the predictor-corrector)
    real(dp) :: t = 0, t_stop = 0     ! time (s) and the end of this call
    real(dp) :: tpos = 0              ! the time of the fluid's current positions (moving solids)
    integer(i8) :: nstep = 0          ! step counter
    real(dp) :: dt = 0, hdt = 0       ! this step's size and its half (s)
    logical :: last = .false.         ! this step ends at t_stop
    real(dp) :: t_ad_end = 0, dt_ad = 0  ! dual stepping: end and size of the advective step (s)
    logical :: normals_due = .true.   ! the interface normals are due at the next evaluation
    logical :: rates_ok = .false.     ! s%ax, ay, drho, dconc, xv, yv, mumax hold the current rates
    logical :: lists_ok = .false.     ! sort, lists and decomposition were built for this state
    logical :: derived_ok = .false.   ! s%p, s%cs, s%vol hold the values of the current s%rho
    logical :: guard_done = .false.   ! the last kick checked the guards: their result guard_ib
    integer :: guard_ib = huge(1)     ! lowest id of a failing particle (huge(1): none)
    logical :: pre_ok = .false.       ! the last kick reduced the time-step terms pre_fmax, pre_cv
    real(dp) :: pre_fmax = 0, pre_cv = 0
    ! the call's accounting and failure
    integer :: nsteps = 0, neval = 0
    real(dp) :: dtmin = 0, dtmax = 0
    real(dp) :: info(NINFO) = 0, prof(NPROF) = 0
    integer :: ierr = ERR_OK
    character(len=MSG_LEN) :: msg = ''
  end type step_t

contains

  !> Wall-clock time in seconds.
  function wtime() result(t)
    real(dp) :: t
    integer(i8) :: cnt, rate
    call system_clock(cnt, rate)
    t = real(cnt, dp)/real(rate, dp)
  end function wtime

  !> Allocate the state for nf fluid and nw wall particles. The caller then fills s%x ... and the
  !> walls s%xw ... before run_prepare.
  !> surface, xsph, conc: whether the scene uses surface tension, XSPH and the concentration
  !> (default yes; see state_alloc).
  subroutine run_setup(s, nf, nw, ierr, msg, surface, xsph, conc)
    type(state_t), intent(inout) :: s
    integer, intent(in) :: nf, nw
    integer, intent(out) :: ierr
    character(len=MSG_LEN), intent(out) :: msg
    logical, intent(in), optional :: surface, xsph, conc
    integer :: stat
    ierr = ERR_OK; msg = ''
    call state_alloc(s, nf, nw, stat, surface, xsph, conc)
    if (stat /= 0) then
      ierr = ERR_ALLOC; write (msg, '(a,i0,a)') 'cannot allocate the state of ', nf + nw, ' particles'
    end if
  end subroutine run_setup

  !> Domain limits (m) of the guards and the grid: the tank plus 4h, and twice the tank height when
  !> there is no top wall; exactly the period [0, L] on a periodic axis.
  pure subroutine domain(m, xlo, xhi, ylo, yhi)
    type(model_t), intent(in) :: m
    real(dp), intent(out) :: xlo, xhi, ylo, yhi
    xlo = -4.0_dp*m%h; xhi = m%width + 4.0_dp*m%h
    ylo = -4.0_dp*m%h
    if (m%walls(4)) then
      yhi = m%height + 4.0_dp*m%h
    else
      yhi = 2.0_dp*m%height + 4.0_dp*m%h
    end if
    if (m%periodic_x) then
      xlo = 0; xhi = m%width
    end if
    if (m%periodic_y) then
      ylo = 0; yhi = m%height
    end if
  end subroutine domain

  !> Once per session, after the walls and ghosts are in s: the domain, the cell grid and the sorted
  !> walls and ghosts, which every later call keeps. ierr, msg on failure.
  subroutine run_prepare(m, s, st, ierr, msg)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    type(step_t), intent(out) :: st
    integer, intent(out) :: ierr
    character(len=MSG_LEN), intent(out) :: msg
    integer :: stat, bad
    ierr = ERR_OK; msg = ''
    st%sym = m%integrator == INTEGRATOR_SYMPLECTIC
    ! the symplectic continuity pass of scheme 'paper' keeps its kernel factors for the force pass
    s%cache_fac = st%sym .and. m%scheme /= SCHEME_RIEMANN
    st%skin = m%skin
    st%rlist = 2.0_dp*m%h + st%skin
    call domain(m, st%xlo, st%xhi, st%ylo, st%yhi)
    ! the cells hold a moving solid's longer lists too (rebuild)
    call grid_setup(s%g, st%xlo, st%xhi, st%ylo, st%yhi, st%rlist + merge(MOVER_MARGIN*m%h, 0.0_dp, m%sd%moving), &
                    stat, m%periodic_x, m%periodic_y)
    if (stat == -1) then
      ierr = ERR_CASE
      write (msg, '(a,es10.3,a)') 'periodic_x/periodic_y: the period must be at least 3 (2h + skin) = ', &
        3*st%rlist, ' m'
      return
    else if (stat /= 0) then
      ierr = ERR_ALLOC; msg = 'cannot allocate the cell grid'; return
    end if
    call sort_walls(s, bad)
    if (bad < 0) then
      ierr = ERR_ALLOC; msg = 'cannot allocate the wall sort'; return
    end if
  end subroutine run_prepare

  !> Advance the state from st%t (step counter st%nstep) until t_stop or max_steps steps. s holds the
  !> fluid (x..conc, phase, id) and the walls (run_prepare). st%rates_ok: whether s%ax, ay, drho,
  !> dconc, xv, yv, mumax hold the rates of the current state (the symplectic integrator's carry;
  !> else they are evaluated first); st%lists_ok: whether the sort and lists were built for it.
  !> fresh: build the lists (and start a new advective step) at the start, as at every output time.
  !> On return st%info, st%prof (docs/internals.md), st%ierr and st%msg. comm: the decomposition's
  !> hooks (a comm_t for one process).
  subroutine run_advance(m, s, st, t_stop, max_steps, fresh, comm)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    type(step_t), intent(inout) :: st
    real(dp), intent(in) :: t_stop
    integer, intent(in) :: max_steps
    logical, intent(in) :: fresh
    class(comm_t), intent(inout) :: comm
    integer :: bad, n
    logical :: failed, filter_due
    real(dp) :: tw

    st%ierr = ERR_OK; st%msg = ''
    st%info = 0; st%prof = 0; st%neval = 0
    st%t_stop = t_stop
    st%nsteps = 0; st%dtmin = huge(1.0_dp); st%dtmax = 0; st%dt = 0
    st%guard_done = .false.; st%pre_ok = .false.
    failed = .false.
    st%tpos = st%t
    if (fresh .or. .not. st%lists_ok) then
      ! a state that arrives non-finite names its own particle (before it spreads to neighbours)
      call guards(m, s, st, bad)
      call comm%agree(s, bad, st%ierr, st%msg, st%info)
      if (bad /= 0) then
        st%rates_ok = .false.; return
      end if
      ! fresh lists, so a resumed run builds them at the same steps
      call rebuild(m, s, st, comm, bad, st%rates_ok)
      if (bad /= 0) then
        st%rates_ok = .false.; return
      end if
      n = s%nf
      s%xn(1:n) = s%x(1:n); s%yn(1:n) = s%y(1:n); s%un(1:n) = s%u(1:n); s%vn(1:n) = s%v(1:n)
      s%rhon(1:n) = s%rho(1:n)
      if (m%conc_on) s%concn(1:n) = s%conc(1:n)  ! else C is constant and has no copy
      st%derived_ok = .false.
      st%normals_due = .true.
      st%t_ad_end = st%t; st%dt_ad = 0
    end if
    if (st%sym .and. .not. st%rates_ok) then
      call evaluate(m, s, st, comm, bad)
      if (bad /= 0) failed = .true.
    end if
    do while (st%t < t_stop .and. st%nsteps < max_steps .and. .not. failed)
      st%tpos = st%t
      if (m%dual .and. st%t >= st%t_ad_end - 1.0e-9_dp*st%dt_ad) then
        ! a new advective step: fresh configuration (lists, normals)
        st%dt_ad = advective_step(m, s, st, comm)
        st%t_ad_end = st%t + st%dt_ad
        st%normals_due = .true.
        if (st%nsteps > 0) then
          call rebuild(m, s, st, comm, bad, st%sym)
          if (bad /= 0) then
            failed = .true.; exit
          end if
        end if
      end if
      filter_due = .false.
      if (m%shepard_every > 0) filter_due = mod(st%nstep + 1, int(m%shepard_every, i8)) == 0
      if (st%sym) then
        call step_symplectic(m, s, st, comm,.not. filter_due, bad)
      else
        call step_pc(m, s, st, comm, bad)
      end if
      if (bad /= 0) then
        failed = .true.; exit
      end if
      ! filter and guards
      if (filter_due) then
        tw = wtime()
        call density_filter(m, s, m%mls)
        call comm%exchange(s, EX_RHO)
        st%derived_ok = .false.  ! rho changed: p, cs, vol are recomputed before their next use
        st%prof(P_FILT) = st%prof(P_FILT) + (wtime() - tw)
      end if
      tw = wtime()
      if (st%guard_done) then
        call guard_report(m, s, st, st%guard_ib, bad)  ! checked in the last kick's loop
        st%guard_done = .false.
      else
        call guards(m, s, st, bad)
      end if
      call comm%agree(s, bad, st%ierr, st%msg, st%info)
      st%prof(P_INT) = st%prof(P_INT) + (wtime() - tw)
      if (bad /= 0) then
        call restore(m, s, st); failed = .true.; exit
      end if
      st%nstep = st%nstep + 1; st%nsteps = st%nsteps + 1
      if (st%last) then
        st%t = t_stop
      else
        st%t = st%t + st%dt
      end if
      st%dtmin = min(st%dtmin, st%dt); st%dtmax = max(st%dtmax, st%dt)
    end do
    if (failed) then
      st%rates_ok = .false.; st%lists_ok = .false.
    else if (st%sym) then
      st%rates_ok = .true.
    end if
    call report(m, s, st)
  end subroutine run_advance

  !> The call's diagnostics into st%info, with the derived output fields at the final state.
  subroutine report(m, s, st)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    type(step_t), intent(inout) :: st
    integer :: n
    n = s%nf
    s%p(1:n) = eos_pressure(m, s%phase(1:n), s%rho(1:n))
    st%info(INFO_STEPS) = st%nsteps; st%info(INFO_DT_LAST) = st%dt
    st%info(INFO_DT_MIN) = merge(st%dtmin, 0.0_dp, st%nsteps > 0); st%info(INFO_DT_MAX) = st%dtmax
    if (n > 0) then
      st%info(INFO_MAX_SPEED) = sqrt(maxval(s%u(1:n)**2 + s%v(1:n)**2))
      st%info(INFO_MAX_DENSITY_ERROR) = maxval(abs(s%rho(1:n)/m%rho0(s%phase(1:n)) - 1.0_dp))
    end if
    st%info(INFO_C0_WATER) = m%c0(1); st%info(INFO_C0_AIR) = m%c0(2); st%info(INFO_H) = m%h
    st%info(INFO_KINETIC_ENERGY) = 0.5_dp*sum(s%mass(1:n)*(s%u(1:n)**2 + s%v(1:n)**2))
    st%info(INFO_N_FLUID) = n
    st%info(INFO_EVALUATIONS) = st%neval; st%info(INFO_LIST_BUILDS) = s%nbuild
  end subroutine report

  !> One symplectic step (kick, drift of x with the continuity pass moving rho and C, evaluate,
  !> kick); bad /= 0 on failure (state restored). fuse_end (no filter after this step): the last
  !> kick, the guards and the next step's time-step reductions share one loop (guard_ib, pre_*),
  !> so a step has four parallel loops (drift, continuity, forces, kick) and four barriers.
  subroutine step_symplectic(m, s, st, comm, fuse_end, bad)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    type(step_t), intent(inout) :: st
    class(comm_t), intent(inout) :: comm
    logical, intent(in) :: fuse_end
    integer, intent(out) :: bad
    integer :: i, ib, n
    real(dp) :: t0, d2, fm, cv, xw, dt, hdt, tw
    logical :: updated
    n = s%nf
    tw = wtime()
    if (.not. st%derived_ok) then
      ! the sound speeds and volumes of rho^n (else those of the last evaluation still hold)
      !$omp parallel do simd schedule(static) default(none) shared(s, m, n) private(i) if(n > 4000)
      do i = 1, n
        s%cs(i) = eos_sound(m, s%phase(i), s%rho(i))
        s%vol(i) = s%mass(i)/s%rho(i)
      end do
      !$omp end parallel do simd
    end if
    call choose_dt(m, s, st, comm, bad)
    if (bad /= 0) return
    dt = st%dt; hdt = st%hdt
    ! kick, drift, the copies of level n (rhon, concn, voln: what the continuity pass reads) and
    ! the largest displacement since the last list build; the drift adds XSPH's (xv, yv), or
    ! dt/2 times the transport velocity's a_b carried in the same slots
    xw = merge(hdt, 1.0_dp, m%tvf)
    d2 = 0
    !$omp parallel do simd schedule(static) default(none) shared(s, m, n, dt, hdt, xw) private(i) &
    !$omp   reduction(max:d2) if(n > 4000)
    do i = 1, n
      s%xn(i) = s%x(i); s%yn(i) = s%y(i); s%un(i) = s%u(i); s%vn(i) = s%v(i)
      s%rhon(i) = s%rho(i); s%voln(i) = s%vol(i)
      if (m%conc_on) s%concn(i) = s%conc(i)
      s%u(i) = s%un(i) + hdt*s%ax(i)
      s%v(i) = s%vn(i) + hdt*s%ay(i)
      if (m%drift_on) then
        s%x(i) = s%xn(i) + dt*(s%u(i) + xw*s%xv(i))
        s%y(i) = s%yn(i) + dt*(s%v(i) + xw*s%yv(i))
      else  ! no drift arrays
        s%x(i) = s%xn(i) + dt*s%u(i)
        s%y(i) = s%yn(i) + dt*s%v(i)
      end if
      d2 = max(d2, (s%x(i) - s%xb(i))**2 + (s%y(i) - s%yb(i))**2)
    end do
    !$omp end parallel do simd
    if (m%periodic) then
      call wrap(m, s)
      d2 = -1  ! measured again after the wrap
    end if
    st%prof(P_INT) = st%prof(P_INT) + (wtime() - tw)
    st%tpos = st%t + dt
    call refresh_lists(m, s, st, comm, bad, d2)
    if (bad /= 0) then
      call restore(m, s, st); return
    end if
    n = s%nf
    t0 = wtime()
    call continuity_rates(m, s, dt, updated)
    call comm%exchange(s, EX_CONT)
    ! over MPI the halo copies' rates came from their owners: update every density below
    if (comm%parallel) updated = .false.
    st%prof(P_FORCE) = st%prof(P_FORCE) + (wtime() - t0)
    if (.not. updated) then
      t0 = wtime()
      !$omp parallel do simd schedule(static) default(none) shared(s, m, n, dt) private(i) if(n > 4000)
      do i = 1, n
        s%rho(i) = s%rhon(i) + dt*s%drho(i)
        if (m%conc_on) s%conc(i) = s%concn(i) + dt*s%dconc(i)
        s%p(i) = eos_pressure(m, s%phase(i), s%rho(i))
        s%cs(i) = eos_sound(m, s%phase(i), s%rho(i))
        s%vol(i) = s%mass(i)/s%rho(i)
      end do
      !$omp end parallel do simd
      st%prof(P_INT) = st%prof(P_INT) + (wtime() - t0)
    end if
    ! the lists were checked after the drift; p, cs, vol were set with the density update
    call evaluate(m, s, st, comm, bad, lists_fresh=.true., eos_done=.true.)
    if (bad /= 0) then
      call restore(m, s, st); return
    end if
    tw = wtime()
    if (fuse_end) then
      ib = huge(1); fm = 0; cv = huge(1.0_dp)
      !$omp parallel do schedule(static) default(none) shared(s, m, st, n, hdt) private(i) &
      !$omp   reduction(min:ib, cv) reduction(max:fm) if(n > 4000)
      do i = 1, n
        s%u(i) = s%u(i) + hdt*s%ax(i)
        s%v(i) = s%v(i) + hdt*s%ay(i)
        if (failure_kind(m, s, st, i) > 0) ib = min(ib, s%id(i))
        fm = max(fm, s%ax(i)**2 + s%ay(i)**2)
        cv = min(cv, m%h/(s%cs(i) + s%mumax(i)))
      end do
      !$omp end parallel do
      st%guard_ib = ib; st%guard_done = .true.
      st%pre_fmax = fm; st%pre_cv = cv; st%pre_ok = .true.
    else
      !$omp parallel do simd schedule(static) default(none) shared(s, n, hdt) private(i) if(n > 4000)
      do i = 1, n
        s%u(i) = s%u(i) + hdt*s%ax(i)
        s%v(i) = s%v(i) + hdt*s%ay(i)
      end do
      !$omp end parallel do simd
    end if
    st%prof(P_INT) = st%prof(P_INT) + (wtime() - tw)
  end subroutine step_symplectic

  !> One predictor-corrector step (two evaluations); bad /= 0 on failure (state restored).
  subroutine step_pc(m, s, st, comm, bad)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    type(step_t), intent(inout) :: st
    class(comm_t), intent(inout) :: comm
    integer, intent(out) :: bad
    integer :: i, n
    real(dp) :: xw, hdt, tw
    ! 1. rates at level n
    call evaluate(m, s, st, comm, bad)
    if (bad /= 0) return
    tw = wtime()
    call choose_dt(m, s, st, comm, bad)
    if (bad /= 0) return
    hdt = st%hdt
    n = s%nf
    xw = merge(hdt, 1.0_dp, m%tvf)
    !$omp parallel do simd schedule(static) default(none) shared(s, m, n, hdt, xw) private(i) if(n > 4000)
    do i = 1, n
      s%xn(i) = s%x(i); s%yn(i) = s%y(i); s%un(i) = s%u(i); s%vn(i) = s%v(i)
      s%rhon(i) = s%rho(i)
      if (m%conc_on) s%concn(i) = s%conc(i)
      ! 2. predictor
      if (m%drift_on) then
        s%x(i) = s%xn(i) + hdt*(s%u(i) + xw*s%xv(i))
        s%y(i) = s%yn(i) + hdt*(s%v(i) + xw*s%yv(i))
      else
        s%x(i) = s%xn(i) + hdt*s%u(i)
        s%y(i) = s%yn(i) + hdt*s%v(i)
      end if
      s%u(i) = s%un(i) + hdt*s%ax(i)
      s%v(i) = s%vn(i) + hdt*s%ay(i)
      s%rho(i) = s%rhon(i) + hdt*s%drho(i)
      if (m%conc_on) s%conc(i) = s%concn(i) + hdt*s%dconc(i)
    end do
    !$omp end parallel do simd
    if (m%periodic) call wrap(m, s)
    st%prof(P_INT) = st%prof(P_INT) + (wtime() - tw)
    ! 3. rates at the half step
    st%tpos = st%t + hdt
    call evaluate(m, s, st, comm, bad)
    if (bad /= 0) then
      call restore(m, s, st); return
    end if
    tw = wtime()
    n = s%nf
    ! 4. corrector and final extrapolation
    !$omp parallel do simd schedule(static) default(none) shared(s, m, n, hdt, xw) private(i) if(n > 4000)
    do i = 1, n
      if (m%drift_on) then
        s%x(i) = 2.0_dp*(s%xn(i) + hdt*(s%u(i) + xw*s%xv(i))) - s%xn(i)
        s%y(i) = 2.0_dp*(s%yn(i) + hdt*(s%v(i) + xw*s%yv(i))) - s%yn(i)
      else
        s%x(i) = 2.0_dp*(s%xn(i) + hdt*s%u(i)) - s%xn(i)
        s%y(i) = 2.0_dp*(s%yn(i) + hdt*s%v(i)) - s%yn(i)
      end if
      s%u(i) = 2.0_dp*(s%un(i) + hdt*s%ax(i)) - s%un(i)
      s%v(i) = 2.0_dp*(s%vn(i) + hdt*s%ay(i)) - s%vn(i)
      s%rho(i) = 2.0_dp*(s%rhon(i) + hdt*s%drho(i)) - s%rhon(i)
      if (m%conc_on) s%conc(i) = 2.0_dp*(s%concn(i) + hdt*s%dconc(i)) - s%concn(i)
    end do
    !$omp end parallel do simd
    if (m%periodic) call wrap(m, s)
    st%prof(P_INT) = st%prof(P_INT) + (wtime() - tw)
  end subroutine step_pc

  !> dt of this step (sets st%dt, st%hdt, st%last); bad = -1 when the step collapsed.
  subroutine choose_dt(m, s, st, comm, bad)
    type(model_t), intent(in) :: m
    type(state_t), intent(in) :: s
    type(step_t), intent(inout) :: st
    class(comm_t), intent(inout) :: comm
    integer, intent(out) :: bad
    real(dp) :: dt
    bad = 0
    dt = time_step(m, s, st, comm)
    if (m%dual) then
      ! acoustic steps fill the advective step exactly, without a sliver at its end
      if (st%t_ad_end - st%t <= dt) then
        dt = st%t_ad_end - st%t
      else if (st%t_ad_end - st%t < 2.0_dp*dt) then
        dt = 0.5_dp*(st%t_ad_end - st%t)
      end if
    end if
    st%last = .false.
    if (st%t + dt >= st%t_stop) then
      dt = st%t_stop - st%t; st%last = .true.
    end if
    if (.not. (dt > 1.0e-14_dp*max(1.0_dp, st%t))) then
      st%ierr = ERR_SOLVER; st%info(INFO_FAIL_KIND) = FAIL_TIME_STEP
      write (st%msg, '(a,i0,a,es12.5,a,es11.3e3,a)') 'step ', st%nstep + 1, ', t = ', st%t, &
        ' s: the time step collapsed (dt = ', dt, ' s)'
      bad = -1
    end if
    st%dt = dt; st%hdt = 0.5_dp*dt
  end subroutine choose_dt

  !> Sort the fluid by cell and build the neighbour lists (carry: keep the rates with their
  !> particles); bad /= 0 on failure (st%ierr, st%msg set).
  subroutine rebuild(m, s, st, comm, bad, carry)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    type(step_t), intent(inout) :: st
    class(comm_t), intent(inout) :: comm
    integer, intent(out) :: bad
    logical, intent(in) :: carry
    real(dp) :: t0, rw, rg
    integer :: stat
    t0 = wtime()
    st%lists_ok = .false.
    ! a decomposition migrates and refreshes the halo here (the local count s%nf changes)
    call comm%redistribute(s, stat)
    if (stat /= 0) then
      st%ierr = ERR_ALLOC; bad = -1; st%msg = 'the halo exchange failed (no memory, or a particle was lost)'
    else
      call sort_fluid(s, bad, with_rates=carry)
      if (bad > 0) call fail_out(s, st, FAIL_DOMAIN, bad, 'position', 'left the domain')
    end if
    call comm%agree(s, bad, st%ierr, st%msg, st%info)
    if (bad /= 0) return
    call comm%indexed(s)
    if (m%sd%moving) then
      ! the moving solids' ghosts and walls placed at the fluid's time and sorted anew
      call solids_reset(m, s, st%tpos)
      call sort_walls(s, stat, drop=.true.)
      if (stat /= 0) then
        st%ierr = ERR_ALLOC; bad = -1; st%msg = 'cannot sort the moving solids (no memory)'
      end if
      call comm%agree(s, bad, st%ierr, st%msg, st%info)
      if (bad /= 0) return
    end if
    ! walls: the repulsive range (2h) or the backstop's (dx/2) plus the along-wall spacing
    rw = 2.0_dp*m%h + 0.5_dp*m%dx + st%skin
    ! a moving solid's ghosts and walls are listed MOVER_MARGIN h further out, so the solid may
    ! move skin/2 + that margin before the lists are rebuilt (a gate lifted at 3.46 m/s crossed
    ! skin/2 in three steps: every third step rebuilt and re-sorted, 3.8 times the cost at H/20)
    rg = st%rlist + merge(MOVER_MARGIN*m%h, 0.0_dp, m%sd%moving)
    rw = rw + merge(MOVER_MARGIN*m%h, 0.0_dp, m%sd%moving)
    call build_lists(s, st%rlist**2, rg**2, rw**2, stat)
    if (stat /= 0) then
      st%ierr = ERR_ALLOC; bad = -1
      write (st%msg, '(a,i0,a)') 'cannot allocate the neighbour lists of ', s%nf, ' particles'
    end if
    call comm%agree(s, bad, st%ierr, st%msg, st%info)
    if (bad == 0) st%lists_ok = .true.
    st%prof(P_NEIGH) = st%prof(P_NEIGH) + (wtime() - t0)
  end subroutine rebuild

  !> Rates of every fluid particle at the current state (lists rebuilt first when a particle has
  !> moved more than skin/2 since the last build); bad /= 0 on failure.
  subroutine evaluate(m, s, st, comm, bad, lists_fresh, eos_done)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    type(step_t), intent(inout) :: st
    class(comm_t), intent(inout) :: comm
    integer, intent(out) :: bad
    logical, intent(in), optional :: lists_fresh, eos_done
    real(dp) :: t0
    integer :: i, n
    bad = 0
    if (.not. present(lists_fresh)) call refresh_lists(m, s, st, comm, bad)
    if (bad /= 0) return
    n = s%nf
    if (.not. present(eos_done)) then
      t0 = wtime()
      !$omp parallel do simd schedule(static) default(none) shared(s, m, n) private(i) if(n > 4000)
      do i = 1, n
        s%p(i) = eos_pressure(m, s%phase(i), s%rho(i))
        s%cs(i) = eos_sound(m, s%phase(i), s%rho(i))
        s%vol(i) = s%mass(i)/s%rho(i)
      end do
      !$omp end parallel do simd
      st%prof(P_INT) = st%prof(P_INT) + (wtime() - t0)
    end if
    st%derived_ok = .true.
    if (m%st_on .and. (st%normals_due .or. .not. m%dual)) then
      t0 = wtime()
      call interface_normals(m, s)
      call comm%exchange(s, EX_NORMALS)
      st%normals_due = .false.
      st%prof(P_ST) = st%prof(P_ST) + (wtime() - t0)
    end if
    t0 = wtime()
    call fluid_forces(m, s)
    call comm%exchange(s, EX_RATES)
    st%neval = st%neval + 1
    st%prof(P_FORCE) = st%prof(P_FORCE) + (wtime() - t0)
  end subroutine evaluate

  !> Rebuild the neighbour lists when a particle has moved more than skin/2 since the last build.
  !> d2_known: the largest squared displacement when the caller has measured it (< 0: not).
  subroutine refresh_lists(m, s, st, comm, bad, d2_known)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    type(step_t), intent(inout) :: st
    class(comm_t), intent(inout) :: comm
    integer, intent(out) :: bad
    real(dp), intent(in), optional :: d2_known
    real(dp) :: t0, d2
    bad = 0
    t0 = wtime()
    d2 = -1
    if (present(d2_known)) d2 = d2_known
    if (d2 < 0) d2 = max_displacement2(s)
    d2 = comm%allmax(d2)
    if (m%sd%moving) then
      ! a moving solid: placed at the fluid's time; a ghost may come no closer unseen than a
      ! fluid particle may, so the solids' displacement since the build has the same bound
      call solids_move(m, s, st%tpos)
      if (solids_moved(m, s, st%tpos) > 0.5_dp*st%skin + MOVER_MARGIN*m%h) d2 = huge(1.0_dp)
    end if
    ! the check's time; a rebuild counts its own (it was counted twice, so the parts of --profile
    ! added up to more than the run's wall time)
    st%prof(P_NEIGH) = st%prof(P_NEIGH) + (wtime() - t0)
    if (d2 > (0.5_dp*st%skin)**2) call rebuild(m, s, st, comm, bad, .false.)
  end subroutine refresh_lists

  !> The limits that do not depend on the sound speed (s): viscous, capillary, diffusion.
  pure function slow_limits(m) result(dt_)
    type(model_t), intent(in) :: m
    real(dp) :: dt_, nu
    dt_ = huge(1.0_dp)
    if (m%laminar) then
      nu = m%mu(1)/m%rho0(1)
      if (m%two_phase) nu = max(nu, m%mu(2)/m%rho0(2))
      if (nu > 0) dt_ = min(dt_, 0.125_dp*m%h**2/nu)
    end if
    if (m%st_on) dt_ = min(dt_, 0.25_dp*sqrt(m%rho0(2)*m%h**3/(2.0_dp*pi*m%sigma)))
    if (m%conc_on .and. maxval(m%diff) > 0) dt_ = min(dt_, 0.125_dp*m%h**2/maxval(m%diff))
  end function slow_limits

  !> Advective step (s) of dual time stepping: cfl_advective h / max|v| and the slow limits.
  function advective_step(m, s, st, comm) result(dt_)
    type(model_t), intent(in) :: m
    type(state_t), intent(in) :: s
    type(step_t), intent(in) :: st
    class(comm_t), intent(inout) :: comm
    real(dp) :: dt_, vmax
    integer :: n
    n = s%nf
    vmax = comm%allmax(sqrt(maxval(s%u(1:n)**2 + s%v(1:n)**2)))
    dt_ = slow_limits(m)
    ! a fluid at rest: bounded by the speed a free fall reaches over h, sqrt(g h)
    vmax = max(vmax, sqrt(max(m%gravity, 1.0e-12_dp)*m%h), 1.0e-12_dp)
    dt_ = min(dt_, m%cfl_ad*m%h/vmax)
    if (st%skin < 0) dt_ = 0  ! (st is read for the interface's uniformity only)
  end function advective_step

  !> Acoustic (single-criterion) time step (s) from the rates in s.
  function time_step(m, s, st, comm) result(dt_)
    type(model_t), intent(in) :: m
    type(state_t), intent(in) :: s
    type(step_t), intent(inout) :: st
    class(comm_t), intent(inout) :: comm
    real(dp) :: dt_, fmax, cv, a2
    integer :: i, n
    n = s%nf
    fmax = 0; cv = huge(1.0_dp)
    if (st%pre_ok) then
      ! reduced with the last kick (same rates, same sound speeds)
      fmax = st%pre_fmax; cv = st%pre_cv; st%pre_ok = .false.
    else
      !$omp parallel do schedule(static) default(none) shared(s, m, n) private(i, a2) &
      !$omp   reduction(max:fmax) reduction(min:cv) if(n > 4000)
      do i = 1, n
        a2 = s%ax(i)**2 + s%ay(i)**2
        fmax = max(fmax, a2)
        cv = min(cv, m%h/(s%cs(i) + s%mumax(i)))
      end do
      !$omp end parallel do
    end if
    fmax = sqrt(comm%allmax(fmax)); cv = comm%allmin(cv)
    dt_ = cv
    if (fmax > 0) dt_ = min(dt_, sqrt(m%h/fmax))
    dt_ = m%cfl*dt_
    if (.not. m%dual) dt_ = min(dt_, slow_limits(m))
  end function time_step

  !> Take the positions on periodic axes back into the period [0, L).
  subroutine wrap(m, s)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    integer :: n
    n = s%nf
    if (m%periodic_x) s%x(1:n) = modulo(s%x(1:n), m%width)
    if (m%periodic_y) s%y(1:n) = modulo(s%y(1:n), m%height)
  end subroutine wrap

  !> Back to the level-n copies of the failed step.
  subroutine restore(m, s, st)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    type(step_t), intent(inout) :: st
    integer :: n
    n = s%nf
    st%derived_ok = .false.
    s%x(1:n) = s%xn(1:n); s%y(1:n) = s%yn(1:n); s%u(1:n) = s%un(1:n); s%v(1:n) = s%vn(1:n)
    s%rho(1:n) = s%rhon(1:n)
    if (m%conc_on) s%conc(1:n) = s%concn(1:n)
  end subroutine restore

  !> The failure of particle i (kind_ one of FAIL_*) into st%ierr, st%msg and st%info.
  subroutine fail_out(s, st, kind_, i, what, why)
    type(state_t), intent(in) :: s
    type(step_t), intent(inout) :: st
    integer, intent(in) :: kind_, i
    character(len=*), intent(in) :: what, why
    st%ierr = ERR_SOLVER
    st%info(INFO_FAIL_KIND) = kind_
    st%info(INFO_FAIL_PARTICLE) = s%ext(s%id(i))
    write (st%msg, '(a,i0,a,es12.5,a,i0,3a,2(es11.4,a),4a)') 'step ', st%nstep + 1, ', t = ', st%t, &
      ' s: particle ', s%ext(s%id(i)), ' (', trim(phase_name(s%phase(i))), ') at (', s%x(i), ', ', s%y(i), &
      ') m: ', what, ' ', why
  end subroutine fail_out

  !> Density ratio of particle i that the guard bounds: rho/rho0 for water (weak compressibility:
  !> a case whose sound speed is too low for its depth fails at t = 0), rho/rho_init for air, with
  !> rho_init = m/dx^2 its density in the hydrostatic initial state. With one sound speed
  !> (scheme 'riemann') the air is 1e3 times softer than the water, and a submerged bubble
  !> starts, by design, several times denser than rho0_air (4x under the 1.2 m head of the rising
  !> bubble); the guard catches departures from that state.
  pure real(dp) function guard_ratio(m, s, i) result(ratio)
    type(model_t), intent(in) :: m
    type(state_t), intent(in) :: s
    integer, intent(in) :: i
    if (s%phase(i) == PHASE_AIR) then
      ratio = s%rho(i)*m%vol0/s%mass(i)
    else
      ratio = s%rho(i)/m%rho0(s%phase(i))
    end if
  end function guard_ratio

  !> Kind of failure of particle i: 0 none, 1 not finite, 2 density, 3 domain, 4 through a wall.
  pure integer function failure_kind(m, s, st, i) result(kind)
    type(model_t), intent(in) :: m
    type(state_t), intent(in) :: s
    type(step_t), intent(in) :: st
    integer, intent(in) :: i
    real(dp) :: ratio, tol, rmax
    tol = 0.5_dp*m%dx
    kind = 0
    if (.not. (ieee_is_finite(s%x(i)) .and. ieee_is_finite(s%y(i)) .and. ieee_is_finite(s%u(i)) &
               .and. ieee_is_finite(s%v(i)) .and. ieee_is_finite(s%rho(i)) &
               .and. ieee_is_finite(s%conc(i)))) then
      kind = 1
    else
      ratio = guard_ratio(m, s, i)
      rmax = merge(m%rho_max_air, m%rho_max_ratio, s%phase(i) == PHASE_AIR)
      if (ratio < m%rho_min_ratio .or. ratio > rmax) then
        kind = 2
      else if (s%x(i) < st%xlo .or. s%x(i) > st%xhi .or. s%y(i) < st%ylo .or. s%y(i) > st%yhi) then
        kind = 3
      else if ((m%walls(1) .and. s%x(i) < -tol) .or. (m%walls(2) .and. s%x(i) > m%width + tol) .or. &
               (m%walls(3) .and. s%y(i) < -tol) .or. (m%walls(4) .and. s%y(i) > m%height + tol)) then
        kind = 4
      end if
    end if
  end function failure_kind

  !> Check every particle; bad = index of the failing particle of lowest id (0 if none), with
  !> st%ierr and st%msg set.
  subroutine guards(m, s, st, bad)
    type(model_t), intent(in) :: m
    type(state_t), intent(in) :: s
    type(step_t), intent(inout) :: st
    integer, intent(out) :: bad
    integer :: i, ib, n
    n = s%nf
    ib = huge(1)
    !$omp parallel do schedule(static) default(none) shared(m, s, st, n) private(i) reduction(min:ib) &
    !$omp   if(n > 4000)
    do i = 1, n
      if (failure_kind(m, s, st, i) > 0) ib = min(ib, s%id(i))
    end do
    !$omp end parallel do
    call guard_report(m, s, st, ib, bad)
  end subroutine guards

  !> bad = index of the failing particle with id ib (huge(1): none, bad = 0), st%ierr and st%msg set.
  subroutine guard_report(m, s, st, ib, bad)
    type(model_t), intent(in) :: m
    type(state_t), intent(in) :: s
    type(step_t), intent(inout) :: st
    integer, intent(in) :: ib
    integer, intent(out) :: bad
    integer :: i, kb
    character(len=120) :: why
    character(len=12) :: what
    real(dp) :: rmax
    bad = 0
    if (ib == huge(1)) return
    do i = 1, s%nf
      if (s%id(i) == ib) bad = i
    end do
    i = bad
    kb = failure_kind(m, s, st, i)
    select case (kb)
    case (1)
      call fail_out(s, st, FAIL_NAN, i, 'state', 'is NaN or Inf (x, y, u, v, rho or conc)')
    case (2)
      what = 'rho/rho0'; rmax = m%rho_max_ratio
      if (s%phase(i) == PHASE_AIR) then
        what = 'rho/rho_init'; rmax = m%rho_max_air
      end if
      write (why, '(2a,es11.4,a,f6.3,a,f7.3,a)') trim(what), ' = ', guard_ratio(m, s, i), &
        ' outside [', m%rho_min_ratio, ', ', rmax, '] (rho_min_ratio, rho_max_ratio)'
      call fail_out(s, st, FAIL_DENSITY, i, 'density', trim(why))
    case (3)
      call fail_out(s, st, FAIL_DOMAIN, i, 'position', 'left the domain')
    case (4)
      call fail_out(s, st, FAIL_WALL, i, 'position', 'went through a wall')
    end select
  end subroutine guard_report
end module sph2p_integrator
