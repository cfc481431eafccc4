# Outcome of fitting one instance.
uint32 instance_id
bool success
# Empty on success; otherwise why the instance was not fitted (e.g. "empty cloud", "12 points < 50").
string reason
# True when the SQ is an earlier request's fit of the same, unchanged view (the object and its
# surroundings look as they did when it was fitted); false when fitted for this request.
bool reused
