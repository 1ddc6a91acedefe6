!> sph2p_api: the only module f2py sees (Python module sph2p._core; built with MPI, the same API is
!> also sph2p._core_mpi, whose advance splits each call over the MPI ranks: docs/mpi.md). Plain
!> arrays and scalars with iso_c_binding kinds (f2py maps real(dp) dummies to single precision
!> silently, c_double it maps right); no derived types, no allocatable dummies, subroutines only,
!> explicit shapes with n first. Every routine that can fail returns ierr (0 ok, 1 case, 2 solver, 3
!> allocation, 4 I/O) and errmsg; none stops. Two ways to advance: advance is stateless (the caller
!> owns the arrays, the time and the step counter; every call builds its state afresh), and a
!> session (sim_open ... sim_close) keeps one simulation in the core between calls, its walls,
!> ghosts, sorted state and neighbour lists included, as long as the caller's arrays come back
!> unchanged: its handle is the address of the session (an integer the caller keeps and passes
!> back; nothing is held in this module). A case crosses as numbers, never as a file: rv(nr)
!> (float64, every real parameter, arrays expanded) and iv(ni) (int32: ints, logicals 0/1, options
!> as their codes), laid out by the RV_* / IV_* constants that tools/gen_params.py generates from
!> python/sph2p/schema.py (sph2p_params). The caller resolves a case once (resolve: validation,
!> particle counts, automatic values filled into rv) and passes the resolved arrays to
!> init_particles and every advance.
module sph2p_api
  use, intrinsic :: iso_c_binding, only: c_double, c_int, c_int64_t, c_ptr, c_loc, c_f_pointer
  use sph2p_kinds, only: dp, i8, ERR_OK, ERR_CASE, ERR_ALLOC, MSG_LEN, PHASE_WATER, PHASE_AIR, int_str
  ! the layout's lengths under other names: nr, ni are the dummies' names f2py shows
  use sph2p_params, only: case_t, NR_CORE => NR, NI_CORE => NI, NINFO, NPROF, case_to_arrays
  use sph2p_model, only: model_t, model_build, eos_sound
  use sph2p_state, only: state_t
  use sph2p_kernel, only: kernel_w, kernel_fac, kernel_alpha
  use sph2p_neighbours, only: grid_setup, sort_fluid, row_range, build_lists, max_displacement2
  use sph2p_surface, only: interface_normals
  use sph2p_forces, only: fluid_forces
  use sph2p_filter, only: density_filter
  use sph2p_integrator, only: run_setup
  use sph2p_run, only: case_of_arrays, case_resolve, init_arrays, advance_arrays, session_t, session_open, &
                       session_put, session_same, session_advance, session_get, SESSION_MAGIC
  use sph2p_comm, only: comm_t
  use sph2p_case, only: case_parse
  use sph2p_solids, only: solids_t, solids_build, solid_pose, pose_apply
  ! built twice (meson.build): sph2p._core with the serial stub of this module
  ! (fortran/sph2p_mpi_stub.f90), sph2p._core_mpi with the decomposition (fortran/sph2p_mpi.f90)
  use sph2p_mpi, only: par_new_comm
  use sph2p_plan, only: output_count, output_time, chunk_steps, run_estimate
  implicit none
  private
  public :: layout, defaults, resolve, init_particles, advance, sim_open, sim_advance, sim_close, &
            plan, output_times, call_steps, &
            kernel_eval, neighbour_count, interface_geometry, list_check, pair_rates, filter_once, &
            solid_place, solid_outline, case_text

contains

  !> The points (x0(i), y0(i)) of solid k (1-based) of the case rv, iv in its pose at t = 0,
  !> placed where the solid's motion puts them at time t (s): (x(i), y(i)) (m). A fixed solid, or
  !> k = 0, leaves them where they are. ierr = ERR_CASE for a k out of range.
  subroutine solid_place(nr, rv, ni, iv, k, t, n, x0, y0, x, y, ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni, k, n
    real(c_double), intent(in) :: rv(nr), t, x0(n), y0(n)
    integer(c_int), intent(in) :: iv(ni)
    real(c_double), intent(out) :: x(n), y(n)
    integer(c_int), intent(out) :: ierr
    character(len=512), intent(out) :: errmsg
    type(solids_t) :: sd
    integer :: i
    real(dp) :: u, v, ax, ay, xi, yi
    x = x0; y = y0
    ierr = ERR_OK; errmsg = ''
    if (k == 0) return
    call case_solids(nr, rv, ni, iv, k, 'solid_place', sd, ierr, errmsg)
    if (ierr /= ERR_OK) return
    do i = 1, n
      call pose_apply(solid_pose(sd, k, real(t, dp)), real(x0(i), dp), real(y0(i), dp), xi, yi, u, v, ax, ay)
      x(i) = xi; y(i) = yi
    end do
  end subroutine solid_place

  !> The segments of solid k (1-based) of the case rv, iv in its pose at t = 0: n of them (at most
  !> nmax), from (ax, ay) to (bx, by) (m), with the unit normal (snx, sny) that points into the
  !> fluid. ierr = ERR_CASE for a k out of range or more than nmax segments.
  subroutine solid_outline(nr, rv, ni, iv, k, nmax, n, ax, ay, bx, by, snx, sny, ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni, k, nmax
    real(c_double), intent(in) :: rv(nr)
    integer(c_int), intent(in) :: iv(ni)
    integer(c_int), intent(out) :: n
    real(c_double), intent(out) :: ax(nmax), ay(nmax), bx(nmax), by(nmax), snx(nmax), sny(nmax)
    integer(c_int), intent(out) :: ierr
    character(len=512), intent(out) :: errmsg
    type(solids_t) :: sd
    integer :: lo, hi
    n = 0; ax = 0; ay = 0; bx = 0; by = 0; snx = 0; sny = 0
    call case_solids(nr, rv, ni, iv, k, 'solid_outline', sd, ierr, errmsg)
    if (ierr /= ERR_OK) return
    lo = sd%first(k); hi = sd%last(k)
    if (hi - lo + 1 > nmax) then
      ierr = ERR_CASE
      errmsg = 'solid_outline: solid '//int_str(k)//' has more than '//int_str(nmax)//' segments'
    else if (hi >= lo) then
      n = hi - lo + 1
      ax(1:n) = sd%ax(lo:hi); ay(1:n) = sd%ay(lo:hi); bx(1:n) = sd%bx(lo:hi); by(1:n) = sd%by(lo:hi)
      snx(1:n) = sd%snx(lo:hi); sny(1:n) = sd%sny(lo:hi)
    end if
  end subroutine solid_outline

  !> The solids (sph2p_solids) of the case rv, iv, for solid k of API routine `what` (its name
  !> in the message): ierr = ERR_CASE for a bad case or a k outside 1..MAXB, ERR_ALLOC without memory.
  subroutine case_solids(nr, rv, ni, iv, k, what, sd, ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni, k
    real(c_double), intent(in) :: rv(nr)
    integer(c_int), intent(in) :: iv(ni)
    character(len=*), intent(in) :: what
    type(solids_t), intent(out) :: sd
    integer(c_int), intent(out) :: ierr
    character(len=512), intent(out) :: errmsg
    type(case_t) :: c
    integer :: ie
    character(len=MSG_LEN) :: msg
    call check_lengths(nr, ni, ierr, errmsg)
    if (ierr /= ERR_OK) return
    call case_of_arrays(real(rv, dp), int(iv), c, ie, msg)
    if (ie == ERR_OK .and. (k < 1 .or. k > size(sd%first))) then
      ie = ERR_CASE; msg = what//': no solid '//int_str(k)
    end if
    if (ie == ERR_OK) then
      call solids_build(c, sd, ie)
      if (ie /= 0) then
        ie = ERR_ALLOC; msg = what//': cannot allocate the solids'
      end if
    end if
    ierr = ie; errmsg = msg
  end subroutine case_solids

  !> The case the text of a case file holds, read by the core's own reader (the one sph2p-solver
  !> uses: sph2p_case's case_parse), into rv(nr), iv(ni), not validated. text(nt) and source(ns)
  !> are the file's bytes and its name for messages (character codes 0..255; a case crosses as
  !> numbers here too). Python reads every case file through this as well as through its own
  !> parser and refuses a file the two read differently, so both entry points give a file one
  !> verdict. ierr = 1 (case) with the core's message for a file it refuses.
  subroutine case_text(nt, text, ns, source, nr, rv, ni, iv, ierr, errmsg)
    integer(c_int), intent(in) :: nt, ns, nr, ni
    integer(c_int), intent(in) :: text(nt), source(ns)
    real(c_double), intent(inout) :: rv(nr)
    integer(c_int), intent(inout) :: iv(ni)
    integer(c_int), intent(out) :: ierr
    character(len=512), intent(out) :: errmsg
    integer, parameter :: LINE_MAX = 4096
    character(len=LINE_MAX), allocatable :: lines(:)
    character(len=:), allocatable :: name
    type(case_t) :: c
    real(dp) :: r(NR_CORE)
    integer :: k(NI_CORE), nl, i, col, stat, ie
    character(len=MSG_LEN) :: msg
    call check_lengths(nr, ni, ierr, errmsg)
    if (ierr /= ERR_OK) return
    allocate (character(len=ns) :: name, stat=stat)
    if (stat == 0) then
      do i = 1, ns
        name(i:i) = achar(source(i))
      end do
      nl = 1
      do i = 1, nt
        if (text(i) == 10) nl = nl + 1
      end do
      allocate (lines(nl), stat=stat)
    end if
    if (stat /= 0) then
      ierr = ERR_ALLOC; errmsg = 'cannot hold the case text in memory'; return
    end if
    lines = ''; nl = 1; col = 0
    do i = 1, nt
      if (text(i) == 10) then
        nl = nl + 1; col = 0; cycle
      end if
      if (text(i) == 13 .and. i < nt) then
        if (text(i + 1) == 10) cycle  ! a CRLF line end
      end if
      col = col + 1
      if (col > LINE_MAX) then
        ierr = ERR_CASE
        errmsg = name//': line '//int_str(nl)//' is longer than '//int_str(LINE_MAX)//' characters'
        return
      end if
      lines(nl) (col:col) = achar(text(i))
    end do
    call case_parse(lines, name, c, ie, msg)
    ierr = ie; errmsg = msg
    if (ie /= ERR_OK) return
    call case_to_arrays(c, r, k)
    rv = r; iv = k
  end subroutine case_text

  !> Lengths of the case arrays (nr reals, ni integers) and of info and prof.
  subroutine layout(nr, ni, ninfo_, nprof_)
    integer(c_int), intent(out) :: nr, ni, ninfo_, nprof_
    nr = NR_CORE; ni = NI_CORE; ninfo_ = NINFO; nprof_ = NPROF
  end subroutine layout

  !> Every default into rv(nr), iv(ni) (nr = NR_CORE, ni = NI_CORE, else ierr = 1).
  subroutine defaults(nr, rv, ni, iv, ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni
    real(c_double), intent(inout) :: rv(nr)
    integer(c_int), intent(inout) :: iv(ni)
    integer(c_int), intent(out) :: ierr
    character(len=512), intent(out) :: errmsg
    type(case_t) :: c
    real(dp) :: r(NR_CORE)
    integer :: k(NI_CORE)
    call check_lengths(nr, ni, ierr, errmsg)
    if (ierr /= ERR_OK) return
    call case_to_arrays(c, r, k)
    rv = r; iv = k
  end subroutine defaults

  !> Validate the case in rv, iv, count its particles (nfluid fluid, nwall wall) and fill the
  !> automatic values (c0_water, c0_air, c0_air_factor, h_ref, alpha, alpha_air) into rv.
  subroutine resolve(nr, rv, ni, iv, nfluid, nwall, ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni
    real(c_double), intent(inout) :: rv(nr)
    integer(c_int), intent(inout) :: iv(ni)
    integer(c_int), intent(out) :: nfluid, nwall, ierr
    character(len=512), intent(out) :: errmsg
    type(case_t) :: c
    type(model_t) :: m
    integer :: nf, nw, ie
    real(dp) :: r(NR_CORE)
    integer :: k(NI_CORE)
    character(len=MSG_LEN) :: msg
    nfluid = 0; nwall = 0
    call check_lengths(nr, ni, ierr, errmsg)
    if (ierr /= ERR_OK) return
    call case_of_arrays(real(rv, dp), int(iv), c, ie, msg)
    if (ie == ERR_OK) call case_resolve(c, m, nf, nw, ie, msg)
    if (ie == ERR_OK) then
      call case_to_arrays(c, r, k)
      rv = r; iv = k; nfluid = nf; nwall = nw
    end if
    ierr = ie; errmsg = msg
  end subroutine resolve

  !> The plan of the resolved case rv, iv of nfluid + nwall particles on nthreads threads (0 = the
  !> OpenMP default), as sph2p_plan gives it to the standalone solver too: the estimated steps, step
  !> dt (s) and run time (s), the steps per core call (chunk), the summary line printed before a run
  !> and the large-run notice (blank for a small run); nframes, the number of output times.
  subroutine plan(nr, rv, ni, iv, nfluid, nwall, nthreads, steps, dt, seconds, chunk, nframes, summary, &
                  notice, ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni, nfluid, nwall, nthreads
    real(c_double), intent(in) :: rv(nr)
    integer(c_int), intent(in) :: iv(ni)
    real(c_double), intent(out) :: steps, dt, seconds
    integer(c_int), intent(out) :: chunk, nframes, ierr
    character(len=512), intent(out) :: summary, notice, errmsg
    type(case_t) :: c
    integer :: ie
    character(len=MSG_LEN) :: msg
    steps = 0; dt = 0; seconds = 0; chunk = 0; nframes = 0; summary = ''; notice = ''
    call check_lengths(nr, ni, ierr, errmsg)
    if (ierr /= ERR_OK) return
    call case_of_arrays(real(rv, dp), int(iv), c, ie, msg)
    ierr = ie; errmsg = msg
    if (ie /= ERR_OK) return
    call run_estimate(c, nfluid, nwall, nthreads, steps, dt, seconds, summary, notice)
    chunk = chunk_steps(nfluid + nwall)
    nframes = int(min(output_count(c%t_end, c%dt_out), int(huge(1_c_int), i8)), c_int)
  end subroutine plan

  !> The first n output times of a run to t_end every dt_out (s), as the standalone solver writes
  !> its frames (sph2p_plan); count: how many output times the run has (at most 2**31 - 1).
  subroutine output_times(t_end, dt_out, n, times, count)
    real(c_double), intent(in) :: t_end, dt_out
    integer(c_int), intent(in) :: n
    real(c_double), intent(out) :: times(n)
    integer(c_int), intent(out) :: count
    integer :: k
    count = int(min(output_count(t_end, dt_out), int(huge(1_c_int), i8)), c_int)
    do k = 1, n
      times(k) = output_time(t_end, dt_out, int(k - 1, i8))
    end do
  end subroutine output_times

  !> Steps per call of advance for n particles, as the standalone solver cuts a run (sph2p_plan).
  subroutine call_steps(n, chunk)
    integer(c_int), intent(in) :: n
    integer(c_int), intent(out) :: chunk
    chunk = chunk_steps(int(n))
  end subroutine call_steps

  !> Initial state of the resolved case rv, iv into arrays of length n = nfluid + nwall (resolve).
  subroutine init_particles(nr, rv, ni, iv, n, x, y, u, v, rho, p, mass, conc, phase, ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni, n
    real(c_double), intent(in) :: rv(nr)
    integer(c_int), intent(in) :: iv(ni)
    real(c_double), intent(inout) :: x(n), y(n), u(n), v(n), rho(n), p(n), mass(n), conc(n)
    integer(c_int), intent(inout) :: phase(n)
    integer(c_int), intent(out) :: ierr
    character(len=512), intent(out) :: errmsg
    type(case_t) :: c
    type(model_t) :: m
    integer :: nf, nw, ie
    integer, allocatable :: ph(:)
    character(len=MSG_LEN) :: msg
    call check_lengths(nr, ni, ierr, errmsg)
    if (ierr /= ERR_OK) return
    call case_of_arrays(real(rv, dp), int(iv), c, ie, msg)
    if (ie == ERR_OK) call case_resolve(c, m, nf, nw, ie, msg)
    if (ie == ERR_OK) then
      allocate (ph(n), stat=ie)
      if (ie /= 0) then
        ie = ERR_ALLOC; msg = 'cannot allocate the phase array'
      else
        call init_arrays(c, m, n, x, y, u, v, rho, p, mass, conc, ph, ie, msg)
        phase = ph
      end if
    end if
    ierr = ie; errmsg = msg
  end subroutine init_particles

  !> Advance the resolved case rv, iv from t_in (step nstep_in) to t_stop or max_steps steps, with
  !> nthreads OpenMP threads (0 = default). info(ninfo_), prof(nprof_) (lengths from layout) receive the
  !> diagnostics and seconds per part (docs/internals.md); on ierr = 2 the arrays hold the last good state.
  !> carry(n, 7): the rates the symplectic integrator carries between steps, carry_ok 1 if they
  !> belong to the given state; both are updated to the returned state.
  subroutine advance(nr, rv, ni, iv, n, x, y, u, v, rho, p, mass, conc, phase, carry, carry_ok, t_in, &
                     nstep_in, t_stop, max_steps, nthreads, ninfo_, info, nprof_, prof, t_out, nstep_out, &
                     ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni, n
    real(c_double), intent(in) :: rv(nr)
    integer(c_int), intent(in) :: iv(ni)
    real(c_double), intent(inout) :: x(n), y(n), u(n), v(n), rho(n), p(n), mass(n), conc(n)
    integer(c_int), intent(in) :: phase(n)
    real(c_double), intent(inout) :: carry(n, 7)
    integer(c_int), intent(inout) :: carry_ok
    real(c_double), intent(in) :: t_in, t_stop
    integer(c_int), intent(in) :: nstep_in, max_steps, nthreads, ninfo_, nprof_
    real(c_double), intent(inout) :: info(ninfo_), prof(nprof_)
    real(c_double), intent(out) :: t_out
    integer(c_int), intent(out) :: nstep_out
    integer(c_int), intent(out) :: ierr
    character(len=512), intent(out) :: errmsg
    type(case_t) :: c
    integer :: ie, cok
    integer(i8) :: ns
    real(dp) :: t, inf(NINFO), pr(NPROF)
    character(len=MSG_LEN) :: msg
    class(comm_t), allocatable :: comm
    call set_threads(nthreads)
    t = t_in; ns = nstep_in
    info = 0; prof = 0; t_out = t_in; nstep_out = nstep_in
    call check_lengths(nr, ni, ierr, errmsg)
    if (ierr /= ERR_OK) return
    if (ninfo_ /= NINFO .or. nprof_ /= NPROF) then
      ierr = ERR_CASE
      errmsg = 'info and prof must have the lengths of layout(): '//int_str(NINFO)//' and '//int_str(NPROF)
      return
    end if
    call case_of_arrays(real(rv, dp), int(iv), c, ie, msg)
    if (ie == ERR_OK) then
      cok = carry_ok
      call par_new_comm(comm)  ! sph2p._core: the serial hooks; sph2p._core_mpi: the decomposition
      if (.not. allocated(comm)) then
        ie = ERR_ALLOC; msg = 'cannot allocate the communicator'
      else
        call advance_arrays(c, n, x, y, u, v, rho, p, mass, conc, phase, carry, cok, t, ns, t_stop, &
                            max_steps, inf, pr, ie, msg, comm)
        info = inf; prof = pr; carry_ok = cok
      end if
    end if
    t_out = t; nstep_out = int(ns, c_int); ierr = ie; errmsg = msg
  end subroutine advance

  !> OpenMP threads of the calls that follow (0: leave the default).
  subroutine set_threads(nthreads)
!$  use omp_lib, only: omp_set_num_threads
    integer(c_int), intent(in) :: nthreads
    if (nthreads > 0) then
!$    call omp_set_num_threads(nthreads)
    end if
  end subroutine set_threads

  !> The session behind handle (null when the handle names none).
  function session_of(handle) result(ses)
    integer(c_int64_t), intent(in) :: handle
    type(session_t), pointer :: ses
    type(c_ptr) :: cp
    ses => null()
    if (handle == 0) return
    cp = transfer(handle, cp)
    call c_f_pointer(cp, ses)
    if (ses%magic /= SESSION_MAGIC) ses => null()
  end function session_of

  !> Open a session of the resolved case rv, iv (validated here, once): handle (0 on failure) and the
  !> length n = nfluid + nwall of the arrays it takes and gives. The walls and ghosts are generated
  !> here; sim_advance loads the caller's state. Close it with sim_close.
  subroutine sim_open(nr, rv, ni, iv, handle, n, ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni
    real(c_double), intent(in) :: rv(nr)
    integer(c_int), intent(in) :: iv(ni)
    integer(c_int64_t), intent(out) :: handle
    integer(c_int), intent(out) :: n, ierr
    character(len=512), intent(out) :: errmsg
    type(session_t), pointer :: ses
    type(case_t) :: c
    class(comm_t), allocatable :: comm
    character(len=MSG_LEN) :: msg
    integer :: ie, stat
    handle = 0; n = 0
    call check_lengths(nr, ni, ierr, errmsg)
    if (ierr /= ERR_OK) return
    call case_of_arrays(real(rv, dp), int(iv), c, ie, msg)
    if (ie == ERR_OK) then
      call par_new_comm(comm)
      allocate (ses, stat=stat)
      if (stat /= 0 .or. .not. allocated(comm)) then
        ie = ERR_ALLOC; msg = 'cannot allocate the session'
      else
        call session_open(c, comm, ses, ie, msg)
        if (ie == ERR_OK) then
          handle = transfer(c_loc(ses), handle); n = ses%n
        else
          deallocate (ses)
        end if
      end if
    end if
    ierr = ie; errmsg = msg
  end subroutine sim_open

  !> Advance the session's simulation, held by the caller as arrays of length n (fluid and walls, as
  !> init_particles lays them out) with the carried rates carry(n, 7) (carry_ok = 1 when they hold
  !> those of the state; 7 = NCARRY), the time t_in (s) and the step counter nstep_in, to t_stop or
  !> max_steps steps with nthreads OpenMP threads (0 = default); the arrays come back advanced.
  !> When they hold what the session returned last (bit for bit), the session keeps its sorted
  !> state, neighbour lists and carried rates; else it loads them afresh (the caller changed the
  !> state). fresh = 1 builds the lists afresh first (the driver asks at every output time, so a
  !> resumed run builds them at the same steps as an uninterrupted one). info(ninfo_), prof(nprof_),
  !> t_out, nstep_out and the errors as for advance; on ierr = 2 the arrays hold the last good state.
  subroutine sim_advance(handle, n, x, y, u, v, rho, p, mass, conc, phase, carry, carry_ok, t_in, nstep_in, &
                         t_stop, max_steps, fresh, nthreads, ninfo_, info, nprof_, prof, t_out, nstep_out, &
                         ierr, errmsg)
    integer(c_int64_t), intent(in) :: handle
    integer(c_int), intent(in) :: n
    real(c_double), intent(inout) :: x(n), y(n), u(n), v(n), rho(n), p(n), mass(n), conc(n)
    integer(c_int), intent(in) :: phase(n)
    real(c_double), intent(inout) :: carry(n, 7)
    integer(c_int), intent(inout) :: carry_ok
    real(c_double), intent(in) :: t_in, t_stop
    integer(c_int), intent(in) :: nstep_in, max_steps, fresh, nthreads, ninfo_, nprof_
    real(c_double), intent(inout) :: info(ninfo_), prof(nprof_)
    real(c_double), intent(out) :: t_out
    integer(c_int), intent(out) :: nstep_out, ierr
    character(len=512), intent(out) :: errmsg
    type(session_t), pointer :: ses
    class(comm_t), allocatable :: comm
    real(dp) :: inf(NINFO), pr(NPROF), t
    character(len=MSG_LEN) :: msg, msg2
    integer :: ie, ie2, cok
    integer(i8) :: ns
    t_out = t_in; nstep_out = nstep_in; info = 0; prof = 0
    ses => session_of(handle)
    if (.not. associated(ses)) then
      ierr = ERR_CASE; errmsg = 'no session with this handle (closed, or never opened)'; return
    end if
    if (ninfo_ /= NINFO .or. nprof_ /= NPROF) then
      ierr = ERR_CASE
      errmsg = 'info and prof must have the lengths of layout(): '//int_str(NINFO)//' and '//int_str(NPROF)
      return
    end if
    call set_threads(nthreads)
    ns = nstep_in
    ie = ERR_OK; msg = ''
    if (.not. session_same(ses, n, x, y, u, v, rho, mass, conc, carry, carry_ok, t_in, ns)) then
      call par_new_comm(comm)  ! a fresh decomposition for the new state
      if (.not. allocated(comm)) then
        ierr = ERR_ALLOC; errmsg = 'cannot allocate the communicator'; return
      end if
      call session_put(ses, n, x, y, u, v, rho, mass, conc, phase, carry, carry_ok, t_in, ns, comm, ie, msg)
    end if
    if (ie == ERR_OK) then
      call session_advance(ses, t_stop, max_steps, fresh /= 0, inf, pr, ie, msg)
      info = inf; prof = pr
      call session_get(ses, n, x, y, u, v, rho, p, conc, carry, cok, t, ns, ie2, msg2)
      carry_ok = cok; t_out = t; nstep_out = int(ns, c_int)
      if (ie == ERR_OK .and. ie2 /= ERR_OK) then
        ie = ie2; msg = msg2
      end if
    end if
    ierr = ie; errmsg = msg
  end subroutine sim_advance

  !> Close the session: its memory is freed and the handle names nothing after (a second close of
  !> it does nothing).
  subroutine sim_close(handle)
    integer(c_int64_t), intent(in) :: handle
    type(session_t), pointer :: ses
    ses => session_of(handle)
    if (associated(ses)) then
      ses%magic = 0
      deallocate (ses)
    end if
  end subroutine sim_close

  !> ierr = 1 unless the case arrays have the lengths of this core's layout.
  subroutine check_lengths(nr, ni, ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni
    integer(c_int), intent(out) :: ierr
    character(len=512), intent(out) :: errmsg
    ierr = ERR_OK; errmsg = ''
    if (nr /= NR_CORE .or. ni /= NI_CORE) then
      ierr = ERR_CASE
      errmsg = 'case arrays of length '//int_str(int(nr))//' and '//int_str(int(ni))// &
               ': this core takes '//int_str(NR_CORE)//' reals and '//int_str(NI_CORE)// &
               ' integers (sph2p and its core are from different builds)'
    end if
  end subroutine check_lengths

  !> Kernel value w (1/m^2) and dW/dr (1/m^3) at distances r (m); kernel 1 Wendland, 2 cubic.
  subroutine kernel_eval(n, r, h, kernel, w, dwdr)
    integer(c_int), intent(in) :: n, kernel
    real(c_double), intent(in) :: r(n), h
    real(c_double), intent(out) :: w(n), dwdr(n)
    real(dp) :: a
    a = kernel_alpha(int(kernel), real(h, dp))
    w = kernel_w(int(kernel), r/h, a)
    dwdr = kernel_fac(int(kernel), r/h, a, real(h, dp))*r
  end subroutine kernel_eval

  !> Fluid state of n points (no walls, no ghosts) with the given fields, sorted by cell (sort_fluid)
  !> on cells of size rl (m), with neighbour lists of the pairs closer than rl (build_lists): the
  !> core's own lists, built as the integrator builds them. ok is false when allocation failed or a
  !> point fell outside the grid.
  subroutine point_state(n, x, y, u, v, rho, mass, phase, rl, s, ok)
    integer, intent(in) :: n
    real(dp), intent(in) :: x(n), y(n), u(n), v(n), rho(n), mass(n), rl
    integer, intent(in) :: phase(n)
    type(state_t), intent(inout) :: s
    logical, intent(out) :: ok
    integer :: ie, bad, k, stat
    character(len=MSG_LEN) :: msg
    ok = .false.
    call run_setup(s, n, 0, ie, msg)
    if (ie /= ERR_OK) return
    s%x = x; s%y = y; s%u = u; s%v = v; s%rho = rho; s%mass = mass; s%phase = phase
    s%conc = 0; s%id = [(k, k=1, n)]
    s%xn = x; s%yn = y; s%un = u; s%vn = v; s%rhon = rho; s%concn = 0
    call grid_setup(s%g, minval(x) - 2*rl, maxval(x) + 2*rl, minval(y) - 2*rl, maxval(y) + 2*rl, rl, ie)
    if (ie /= 0) return
    s%g%wstart = 1; s%g%gstart = 1; s%ng = 0
    allocate (s%xg(0), s%yg(0), s%gnx(0), s%gny(0), s%gc(0), s%gns(0), s%gux(0), s%guy(0), stat=stat)
    if (stat /= 0) return
    call sort_fluid(s, bad)
    if (bad /= 0) return
    call build_lists(s, rl*rl, rl*rl, rl*rl, ie)
    ok = ie == 0
  end subroutine point_state

  !> Build a test state of n points (all water, or water/air by colour) with its grid.
  subroutine test_state(n, x, y, h, s, m, colour)
    integer, intent(in) :: n
    real(dp), intent(in) :: x(n), y(n), h
    type(state_t), intent(inout) :: s
    type(model_t), intent(inout) :: m
    real(dp), intent(in), optional :: colour(n)
    type(case_t) :: c
    integer :: ph(n)
    real(dp) :: zero(n), one(n)
    logical :: ok
    c%dx = h/c%h_over_dx; c%gravity = 0; c%alpha = 0
    call model_build(c, 1.0_dp, .true., m)
    m%sigma = 1.0_dp; m%st_on = .true.; m%grenier_on = .false.; m%laminar = .false.
    m%xsph_on = .false.; m%drift_on = .false.
    ph = PHASE_WATER
    if (present(colour)) then
      where (colour < 0.5_dp) ph = PHASE_AIR
    end if
    zero = 0; one = 1
    call point_state(n, x, y, zero, zero, one, one, ph, 2*h, s, ok)
    if (.not. ok) s%nf = 0
  end subroutine test_state

  !> The model of the resolved case rv, iv and the state of n fluid particles (phase 1 water, 2 air;
  !> no walls) with the given fields and the core's neighbour lists, for the test hooks below.
  subroutine hook_state(nr, rv, ni, iv, n, x, y, u, v, rho, mass, phase, s, m, ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni, n
    real(c_double), intent(in) :: rv(nr), x(n), y(n), u(n), v(n), rho(n), mass(n)
    integer(c_int), intent(in) :: iv(ni), phase(n)
    type(state_t), intent(inout) :: s
    type(model_t), intent(inout) :: m
    integer(c_int), intent(out) :: ierr
    character(len=512), intent(out) :: errmsg
    type(case_t) :: c
    integer :: ie
    logical :: ok
    character(len=MSG_LEN) :: msg
    call check_lengths(nr, ni, ierr, errmsg)
    if (ierr /= ERR_OK) return
    call case_of_arrays(real(rv, dp), int(iv), c, ie, msg)
    if (ie /= ERR_OK) then
      ierr = ie; errmsg = msg; return
    end if
    if (any(phase /= PHASE_WATER .and. phase /= PHASE_AIR) .or. n < 1) then
      ierr = ERR_CASE; errmsg = 'test hook: give at least one particle, fluid phases (1, 2) only'; return
    end if
    call model_build(c, c%h_ref, any(phase == PHASE_AIR), m)
    if (m%periodic) then
      ierr = ERR_CASE; errmsg = 'test hook: periodic cases are not supported'; return
    end if
    call point_state(int(n), real(x, dp), real(y, dp), real(u, dp), real(v, dp), real(rho, dp), &
                     real(mass, dp), int(phase), 2*m%h, s, ok)
    if (.not. ok) then
      ierr = ERR_ALLOC; errmsg = 'test hook: cannot build the state'
    end if
  end subroutine hook_state

  !> Test hook: one evaluation of the production force pass (sph2p_forces: the kernel variant, the
  !> gradient correction, pressure forms, viscosities, XSPH and interface terms of the resolved case
  !> rv, iv) for n fluid particles at the given state, with no walls. The pressure p (Pa) is taken
  !> as given, not from rho, so any field can stand in for it; sound speeds from rho. Returns ax, ay
  !> (m/s^2, gravity and body force included), drho (kg/m^3/s) and the XSPH velocity xv, yv (m/s).
  subroutine pair_rates(nr, rv, ni, iv, n, x, y, u, v, rho, p, mass, phase, ax, ay, drho, xv, yv, &
                        ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni, n
    real(c_double), intent(in) :: rv(nr), x(n), y(n), u(n), v(n), rho(n), p(n), mass(n)
    integer(c_int), intent(in) :: iv(ni), phase(n)
    real(c_double), intent(out) :: ax(n), ay(n), drho(n), xv(n), yv(n)
    integer(c_int), intent(out) :: ierr
    character(len=512), intent(out) :: errmsg
    type(state_t) :: s
    type(model_t) :: m
    integer :: i, k
    ax = 0; ay = 0; drho = 0; xv = 0; yv = 0
    call hook_state(nr, rv, ni, iv, n, x, y, u, v, rho, mass, phase, s, m, ierr, errmsg)
    if (ierr /= ERR_OK) return
    do i = 1, s%nf
      s%p(i) = p(s%id(i))
    end do
    s%cs = eos_sound(m, s%phase, s%rho)
    s%vol = s%mass/s%rho
    if (m%st_on) call interface_normals(m, s)
    call fluid_forces(m, s)
    do i = 1, s%nf
      k = s%id(i)
      ax(k) = s%ax(i); ay(k) = s%ay(i); drho(k) = s%drho(i); xv(k) = s%xv(i); yv(k) = s%yv(i)
    end do
  end subroutine pair_rates

  !> Test hook: one pass of the production density filter of the resolved case rv, iv (sph2p_filter:
  !> density_filter 'mls' or 'shepard', its kernel) over n fluid particles with no walls; rho_out
  !> (kg/m^3) the filtered densities.
  subroutine filter_once(nr, rv, ni, iv, n, x, y, rho, mass, phase, rho_out, ierr, errmsg)
    integer(c_int), intent(in) :: nr, ni, n
    real(c_double), intent(in) :: rv(nr), x(n), y(n), rho(n), mass(n)
    integer(c_int), intent(in) :: iv(ni), phase(n)
    real(c_double), intent(out) :: rho_out(n)
    integer(c_int), intent(out) :: ierr
    character(len=512), intent(out) :: errmsg
    type(state_t) :: s
    type(model_t) :: m
    real(c_double) :: zero(n)
    integer :: i
    rho_out = 0; zero = 0
    call hook_state(nr, rv, ni, iv, n, x, y, zero, zero, rho, mass, phase, s, m, ierr, errmsg)
    if (ierr /= ERR_OK) return
    call density_filter(m, s, m%mls)
    do i = 1, s%nf
      rho_out(s%id(i)) = s%rho(i)
    end do
  end subroutine filter_once

  !> Number of other points within radius (m) of each point, by the cell-linked list (cells of 2h,
  !> h = radius/2), for checking against brute force.
  subroutine neighbour_count(n, x, y, radius, counts)
    integer(c_int), intent(in) :: n
    real(c_double), intent(in) :: x(n), y(n), radius
    integer(c_int), intent(out) :: counts(n)
    type(state_t) :: s
    type(model_t) :: m
    integer :: i, j, dj, lo, hi, cnt
    call test_state(int(n), x, y, 0.5_dp*radius, s, m)
    do i = 1, s%nf
      cnt = 0
      do dj = -1, 1
        call row_range(s%g, s%g%cstart, s%cell(i), dj, lo, hi)
        do j = lo, hi
          if (j /= i .and. (s%x(i) - s%x(j))**2 + (s%y(i) - s%y(j))**2 < radius**2) cnt = cnt + 1
        end do
      end do
      counts(s%id(i)) = cnt
    end do
  end subroutine neighbour_count

  !> Move n points with velocities (u, v) (m/s) for nsteps steps of dt (s), keeping neighbour lists
  !> of radius 2h + skin (m) by the integrator's rule (rebuild when a point has moved more than
  !> skin/2 since the last build; enforce = 0 never rebuilds), and compare after every step the
  !> pairs closer than 2h in the lists with a brute-force search: mismatches = pairs missing from the
  !> lists, summed over steps; rebuilds = builds after the first.
  subroutine list_check(n, x, y, u, v, h, skin, nsteps, dt, enforce, mismatches, rebuilds)
    integer(c_int), intent(in) :: n, nsteps, enforce
    real(c_double), intent(in) :: x(n), y(n), u(n), v(n), h, skin, dt
    integer(c_int), intent(out) :: mismatches, rebuilds
    type(state_t) :: s
    type(model_t) :: m
    real(dp), allocatable :: ux(:), vy(:)
    integer :: i, j, k, step, ie, bad, found
    real(dp) :: rl, r2
    rl = 2*h + skin
    mismatches = 0; rebuilds = 0
    call test_state(int(n), x, y, rl/2, s, m)
    allocate (ux(n), vy(n), stat=step)
    if (step /= 0) return
    ux = u; vy = v
    do step = 1, nsteps
      do i = 1, s%nf
        s%x(i) = s%x(i) + dt*ux(s%id(i)); s%y(i) = s%y(i) + dt*vy(s%id(i))
      end do
      if (enforce /= 0 .and. max_displacement2(s) > (0.5_dp*skin)**2) then
        call sort_fluid(s, bad)
        if (bad /= 0) return
        call build_lists(s, rl*rl, rl*rl, rl*rl, ie)
        rebuilds = rebuilds + 1
      end if
      do i = 1, s%nf
        do j = 1, s%nf
          if (j == i) cycle
          r2 = (s%x(i) - s%x(j))**2 + (s%y(i) - s%y(j))**2
          if (r2 >= 4*h*h) cycle
          found = 0
          do k = s%nl_start(i), s%nl_start(i + 1) - 1
            if (s%nl_j(k) == j) found = 1
          end do
          if (found == 0) mismatches = mismatches + 1
        end do
      end do
    end do
  end subroutine list_check

  !> Morris (2000) colour normals n (1/m) and curvature kappa (1/m) of points with colour 1 (water)
  !> or 0 (air) and volumes vol (m^2), through the solver's own surface-tension code path.
  !> kappa = 0 where the normal is not valid.
  subroutine interface_geometry(n, x, y, vol, colour, h, normal_eps, nx, ny, kappa)
    integer(c_int), intent(in) :: n
    real(c_double), intent(in) :: x(n), y(n), vol(n), colour(n), h, normal_eps
    real(c_double), intent(out) :: nx(n), ny(n), kappa(n)
    type(state_t) :: s
    type(model_t) :: m
    integer :: i, k
    real(dp) :: nn
    call test_state(int(n), x, y, real(h, dp), s, m, colour)
    m%normal_thresh = normal_eps/h
    do i = 1, s%nf
      s%vol(i) = vol(s%id(i)); s%mass(i) = vol(s%id(i))
    end do
    s%p = 0; s%cs = 0
    call interface_normals(m, s)
    call fluid_forces(m, s)
    do i = 1, s%nf
      k = s%id(i)
      nx(k) = s%cnx(i); ny(k) = s%cny(i)
      nn = s%cnx(i)**2 + s%cny(i)**2
      kappa(k) = 0
      if (s%nvalid(i)) kappa(k) = (s%ax(i)*s%cnx(i) + s%ay(i)*s%cny(i))/nn
    end do
  end subroutine interface_geometry
end module sph2p_api
