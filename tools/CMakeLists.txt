# Developer tools built with the project (into build/bin): split_by_user writes users-held-out
# train/test CSV splits for checking `fabloc eval`.
add_executable(split_by_user split_by_user.cc)
target_link_libraries(split_by_user PRIVATE fabloc_core)
