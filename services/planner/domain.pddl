; TOSM semantic navigation: the task planner's domain (Joo et al. 2022, section 4.1, Listing 3).
;
; Types: `leafplace` is a planning node, i.e. a leaf place that is neither a Doorway nor an
; Elevator; doorways and elevators are their own place types so that a planner cannot stop in
; them (moving through them is what goto_place_through_doorway, goto_place_through_doorways (two
; doorways in a row: a double-door entrance, an airlock) and move_floor_using_elevator do).
; The problem lists only the places the robot may use, `isConnectedTo` only between them (both
; directions), `distance` for every listed connection, and `canGoThrough`/`canWorkingAt` for every
; usable place; the conditions below re-check them as the paper's Listing 3 does.
; Fixed durations (seconds): get_stuff 10, give_stuff 10, inspect_place 60 (paper), check 2,
; move_floor_using_elevator 60 (paper). The engine reads them from this file.
(define (domain tosm-navigation)
  (:requirements :typing :durative-actions :numeric-fluents :existential-preconditions
                 :universal-preconditions :conditional-effects)
  (:types locatable place - object
          robot stuff - locatable
          leafplace doorway elevator - place)
  (:predicates
    (isLocatedAt ?o - locatable ?p - place)
    (canWorkingAt ?r - robot ?p - place)
    (canGoThrough ?r - robot ?p - place)
    (isConnectedTo ?a - place ?b - place)
    (holding ?r - robot ?s - stuff)
    (deliver_complete ?r - robot ?s - stuff ?p - place)
    (inspect_after ?p - place ?q - place)
    (inspected ?r - robot ?p - place)
    (checked ?r - robot ?p - place))
  (:functions
    (distance ?a - place ?b - place)
    (velocity ?r - robot))

  (:durative-action goto_place
    :parameters (?r - robot ?from ?to - leafplace)
    :duration (= ?duration (/ (distance ?from ?to) (velocity ?r)))
    :condition (and
      (over all (canGoThrough ?r ?from))
      (over all (canGoThrough ?r ?to))
      (over all (canWorkingAt ?r ?from))
      (over all (canWorkingAt ?r ?to))
      (over all (isConnectedTo ?from ?to))
      (at start (isLocatedAt ?r ?from)))
    :effect (and
      (at start (not (isLocatedAt ?r ?from)))
      (at end (isLocatedAt ?r ?to))))

  (:durative-action goto_place_through_doorway
    :parameters (?r - robot ?from ?to - leafplace ?dw - doorway)
    :duration (= ?duration (/ (+ (distance ?from ?dw) (distance ?dw ?to)) (velocity ?r)))
    :condition (and
      (over all (canGoThrough ?r ?from))
      (over all (canGoThrough ?r ?to))
      (over all (canGoThrough ?r ?dw))
      (over all (canWorkingAt ?r ?from))
      (over all (canWorkingAt ?r ?to))
      (over all (canWorkingAt ?r ?dw))
      (over all (isConnectedTo ?from ?dw))
      (over all (isConnectedTo ?dw ?to))
      (at start (isLocatedAt ?r ?from)))
    :effect (and
      (at start (not (isLocatedAt ?r ?from)))
      (at end (isLocatedAt ?r ?to))))

  (:durative-action goto_place_through_doorways
    :parameters (?r - robot ?from ?to - leafplace ?dw1 ?dw2 - doorway)
    :duration (= ?duration (/ (+ (distance ?from ?dw1) (+ (distance ?dw1 ?dw2) (distance ?dw2 ?to))) (velocity ?r)))
    :condition (and
      (over all (canGoThrough ?r ?from))
      (over all (canGoThrough ?r ?to))
      (over all (canGoThrough ?r ?dw1))
      (over all (canGoThrough ?r ?dw2))
      (over all (canWorkingAt ?r ?from))
      (over all (canWorkingAt ?r ?to))
      (over all (canWorkingAt ?r ?dw1))
      (over all (canWorkingAt ?r ?dw2))
      (over all (isConnectedTo ?from ?dw1))
      (over all (isConnectedTo ?dw1 ?dw2))
      (over all (isConnectedTo ?dw2 ?to))
      (at start (isLocatedAt ?r ?from)))
    :effect (and
      (at start (not (isLocatedAt ?r ?from)))
      (at end (isLocatedAt ?r ?to))))

  (:durative-action move_floor_using_elevator
    :parameters (?r - robot ?from ?to - leafplace ?dw_from ?dw_to - doorway ?ev - elevator)
    :duration (= ?duration 60)
    :condition (and
      (over all (canGoThrough ?r ?from))
      (over all (canGoThrough ?r ?to))
      (over all (canGoThrough ?r ?dw_from))
      (over all (canGoThrough ?r ?dw_to))
      (over all (canGoThrough ?r ?ev))
      (over all (canWorkingAt ?r ?from))
      (over all (canWorkingAt ?r ?to))
      (over all (canWorkingAt ?r ?dw_from))
      (over all (canWorkingAt ?r ?dw_to))
      (over all (canWorkingAt ?r ?ev))
      (over all (isConnectedTo ?from ?dw_from))
      (over all (isConnectedTo ?dw_from ?ev))
      (over all (isConnectedTo ?ev ?dw_to))
      (over all (isConnectedTo ?dw_to ?to))
      (at start (isLocatedAt ?r ?from)))
    :effect (and
      (at start (not (isLocatedAt ?r ?from)))
      (at end (isLocatedAt ?r ?to))))

  (:durative-action get_stuff
    :parameters (?r - robot ?s - stuff)
    :duration (= ?duration 10)
    :condition (and
      (at start (exists (?p - leafplace) (and (isLocatedAt ?r ?p) (isLocatedAt ?s ?p))))
      (over all (exists (?p - leafplace) (and (isLocatedAt ?r ?p) (isLocatedAt ?s ?p)))))
    :effect (and
      (at end (holding ?r ?s))))

  (:durative-action give_stuff
    :parameters (?r - robot ?s - stuff)
    :duration (= ?duration 10)
    :condition (and
      (at start (holding ?r ?s))
      (over all (exists (?p - leafplace) (isLocatedAt ?r ?p))))
    :effect (and
      (at end (not (holding ?r ?s)))
      (forall (?p - leafplace)
        (when (at end (isLocatedAt ?r ?p))
              (at end (and (isLocatedAt ?s ?p) (deliver_complete ?r ?s ?p)))))))

  (:durative-action inspect_place
    :parameters (?r - robot ?p - leafplace)
    :duration (= ?duration 60)
    :condition (and
      (at start (isLocatedAt ?r ?p))
      (over all (isLocatedAt ?r ?p))
      (over all (canWorkingAt ?r ?p))
      (at start (forall (?q - leafplace) (imply (inspect_after ?q ?p) (inspected ?r ?q)))))
    :effect (and
      (at end (inspected ?r ?p))))

  (:durative-action check
    :parameters (?r - robot ?p - leafplace)
    :duration (= ?duration 2)
    :condition (and
      (at start (isLocatedAt ?r ?p))
      (over all (isLocatedAt ?r ?p))
      (over all (canWorkingAt ?r ?p)))
    :effect (and
      (at end (checked ?r ?p))))
)
